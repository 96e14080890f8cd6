"""The modal artifact: :class:`Mode` rows and :class:`ModalResult`, with file I/O.

Files (docs/design.md, schema ``cavityrom.modes/1``):

- ``modes.json``: ``{"schema", "config", "modes": [{"bc", "harmonic", "index", "frequency_hz",
  "family", "multiplicity", "energy_share": {"r", "z", "theta"}, "effective_axial_mass_kg",
  "residual"}, ...]}``
- ``modes.csv``: the same rows, one per mode (energy shares as ``share_r``, ``share_z``,
  ``share_theta``; an empty effective mass for n >= 1).
- ``modes.npz``: the mode shapes, one (ndof, k) array per (support, harmonic), key
  ``"<bc>|<n>"``; column ``index - 1`` belongs to the mode with that ``index``.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import NPZ_ERRORS, atomic_path, read_json, write_json, write_text
from ..config import Bound, check_value, validate_value
from ..errors import InputError
from .classify import FAMILIES
from .system import COMPONENTS

__all__ = ["Mode", "ModalResult", "MODES_SCHEMA", "MODE_FIELDS", "check_mode_row", "check_modal_files"]

MODES_SCHEMA = "cavityrom.modes/1"

_CSV_FIELDS = ("bc", "harmonic", "index", "frequency_hz", "family", "multiplicity", "share_r",
               "share_z", "share_theta", "effective_axial_mass_kg", "residual")


@dataclass
class Mode:
    """One mode of one harmonic under one support.

    ``index`` counts from 1 within its (bc, harmonic) pair, rigid modes included and first, so
    the shape is column ``index - 1`` of ``ModalResult.shapes[(bc, harmonic)]``.
    ``effective_axial_mass_kg`` is Γ² (kg) for n = 0 and ``None`` for n >= 1.
    """

    bc: str
    harmonic: int
    index: int
    frequency_hz: float
    family: str
    multiplicity: int
    energy_share: dict[str, float]
    effective_axial_mass_kg: float | None
    residual: float

    @property
    def key(self) -> tuple[str, int]:
        return (self.bc, self.harmonic)


#: A row of ``modes.json``, declared: field -> (type, Bound), checked by :func:`check_mode_row`
#: (``bc`` and ``harmonic`` by the rules of ``modes.supports`` and ``modes.harmonics``).
MODE_FIELDS = {
    "index": (int, Bound("mode number within its (support, harmonic), rigid modes first", lo=1)),
    "frequency_hz": (float, Bound("natural frequency", "Hz", lo=0.0)),
    "family": (str, Bound("mode family", choices=FAMILIES)),
    "multiplicity": (int, Bound("3-D modes the row stands for (2: the sin/cos pair)", lo=1, hi=2)),
    "effective_axial_mass_kg": (float, Bound("effective axial mass (null for n >= 1)", "kg",
                                             lo=0.0)),
    "residual": (float, Bound("relative residual of the eigenpair", lo=0.0)),
}
#: each entry of a row's ``energy_share`` (``r``, ``z``, ``theta``)
ENERGY_SHARE = Bound("kinetic-energy share of one displacement component")


def check_mode_row(row: Any, where: str) -> Mode:
    """A :class:`Mode` from one row of ``modes.json``, every field checked by its declaration.

    Parameters
    ----------
    row : Any
        The JSON value of the row.
    where : str
        The file and row (``"out/modes.json: modes[3]"``), named in the messages.

    Returns
    -------
    Mode

    Raises
    ------
    InputError
        Naming the row and field, the value and what is allowed.
    """
    if not isinstance(row, dict):
        raise InputError(where, "must be a JSON object (a mode row)")
    for name in Mode.__dataclass_fields__:
        if name not in row:
            raise InputError(f"{where}.{name}", "missing")
    values = {"bc": validate_value("modes.supports", row["bc"], f"{where}.bc", item=True),
              "harmonic": validate_value("modes.harmonics", row["harmonic"], f"{where}.harmonic",
                                         item=True)}
    for name, (tp, bound) in MODE_FIELDS.items():
        nullable = name == "effective_axial_mass_kg"
        values[name] = None if nullable and row[name] is None else \
            check_value(f"{where}.{name}", row[name], tp, bound)
    share = row["energy_share"]
    if not isinstance(share, dict) or sorted(share) != sorted(COMPONENTS):
        raise InputError(f"{where}.energy_share", f"must be an object with the keys "
                                                  f"{', '.join(COMPONENTS)}, got {share!r}"[:200])
    values["energy_share"] = {c: check_value(f"{where}.energy_share.{c}", share[c], float,
                                             ENERGY_SHARE) for c in COMPONENTS}
    return Mode(**values)


@dataclass
class ModalResult:
    """Modes of several harmonics and supports, with their shapes.

    Attributes
    ----------
    modes : list of Mode
        Ordered by support, harmonic, index.
    config : dict
        Provenance: the config sections the geometry and fem stages read (``geometry``, ``mesh``,
        ``material``, ``modes``, ``supports``), as plain dicts, and the FE mesh facts (``fe_mesh``).
    shapes : dict
        (bc, harmonic) -> (ndof, k) mass-normalised shapes, in the order of that pair's modes.
    timings : dict
        Step -> seconds of the computation (information).
    cavity : Cavity, optional
        The geometry stage's artifact the shapes live on (not saved; attached on load).
    systems : dict
        Harmonic -> assembled :class:`~cavityrom.fem.HarmonicSystem` (not saved; see
        :meth:`system`).
    operators : FourierOperators, optional
        The operators the systems came from (not saved): :meth:`system` takes a further
        harmonic from them instead of assembling the mesh again.

    Examples
    --------
    >>> r = ModalResult(modes=[Mode("free-free", 0, 1, 0.0, "rigid", 1,
    ...                             {"r": 0.0, "z": 1.0, "theta": 0.0}, 2.0, 0.0)], config={})
    >>> [m.family for m in r.select(bc="free-free", harmonic=0)]
    ['rigid']
    """

    modes: list[Mode]
    config: dict[str, Any] = field(default_factory=dict)
    shapes: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    cavity: Any = field(default=None, repr=False, compare=False)
    systems: dict[int, Any] = field(default_factory=dict, repr=False, compare=False)
    operators: Any = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------------ operators
    @property
    def material(self):
        """The :class:`~cavityrom.config.MaterialConfig` the modes were computed with."""
        from ..config import MaterialConfig

        if "material" not in self.config:
            raise InputError("modes", "the modal result does not record its material")
        return MaterialConfig(**self.config["material"])

    def system(self, harmonic: int):
        """The assembled :class:`~cavityrom.fem.HarmonicSystem` of ``harmonic`` (cached).

        A result loaded from files reassembles it from :attr:`cavity` (the mesh the shapes live
        on) and :attr:`material`, so later stages solve further modes without re-meshing.
        """
        if harmonic not in self.systems and self.operators is not None:
            self.systems[harmonic] = self.operators.system(harmonic)
        if harmonic not in self.systems:
            from .system import assemble

            if self.cavity is None:
                raise InputError("modes", "no mesh attached to the modal result (attach the "
                                          "geometry stage's Cavity as `cavity`)")
            mesh, facets = self.cavity.to_skfem()
            end_mass = tuple(self.config.get("geometry", {}).get("end_mass_kg", (0.0, 0.0)))
            self.systems[harmonic] = assemble(mesh, facets, self.material, harmonic,
                                              end_mass_kg=end_mass)
        return self.systems[harmonic]

    @property
    def end_spring_n_per_m(self) -> float | None:
        """The elastic end support the modes were computed with (``[supports]`` recorded in
        :attr:`config`), N/m; None for ideal clamps."""
        sup = self.config.get("supports", {})
        return float(sup["end_spring_n_per_m"]) if sup.get("end_spring") else None

    def support_system(self, harmonic: int, bc: str):
        """The system of ``harmonic`` under support ``bc`` as the modes were solved: with the end
        spring of :attr:`end_spring_n_per_m` where ``bc`` has one
        (:func:`~cavityrom.fem.springs.with_end_spring`), else :meth:`system` itself."""
        from .springs import with_end_spring

        k = self.end_spring_n_per_m
        system = self.system(harmonic)
        return system if k is None else with_end_spring(system, bc, k)

    def solve(self, bc: str, harmonic: int, count: int):
        """``count`` elastic modes of (``bc``, ``harmonic``) on the same operators (and the same
        end spring, :meth:`support_system`).

        Returns the :class:`~cavityrom.fem.EigenSolution` (rigid modes first).
        """
        from .eigen import solve_modes

        return solve_modes(self.support_system(harmonic, bc), bc, count)

    def select(self, bc: str | None = None, harmonic: int | None = None,
               family: str | None = None) -> list[Mode]:
        """Modes matching every given filter, in stored order."""
        return [m for m in self.modes
                if (bc is None or m.bc == bc) and (harmonic is None or m.harmonic == harmonic)
                and (family is None or m.family == family)]

    def shape(self, mode: Mode) -> np.ndarray:
        """The (ndof,) shape vector of ``mode``."""
        return self.shapes[mode.key][:, mode.index - 1]

    @property
    def supports(self) -> list[str]:
        return list(dict.fromkeys(m.bc for m in self.modes))

    @property
    def harmonics(self) -> list[int]:
        return sorted({m.harmonic for m in self.modes})

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        return {"schema": MODES_SCHEMA, "config": self.config,
                "modes": [asdict(m) for m in self.modes], "timings_s": self.timings}

    def csv_text(self) -> str:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(_CSV_FIELDS)
        for m in self.modes:
            writer.writerow([
                m.bc, m.harmonic, m.index, f"{m.frequency_hz:.9g}", m.family, m.multiplicity,
                f"{m.energy_share['r']:.6f}", f"{m.energy_share['z']:.6f}",
                f"{m.energy_share['theta']:.6f}",
                "" if m.effective_axial_mass_kg is None else f"{m.effective_axial_mass_kg:.9g}",
                f"{m.residual:.3e}",
            ])
        return buf.getvalue()

    def save(self, directory: str | Path) -> list[Path]:
        """Write ``modes.json``, ``modes.csv`` and ``modes.npz`` (atomically) into ``directory``."""
        directory = Path(directory)
        paths = [write_json(directory / "modes.json", self.to_dict()),
                 write_text(directory / "modes.csv", self.csv_text())]
        with atomic_path(directory / "modes.npz") as tmp:
            with open(tmp, "wb") as fh:
                # uncompressed: mode shapes barely compress and zlib costs seconds
                np.savez(fh, **{f"{bc}|{n}": X for (bc, n), X in self.shapes.items()})
        paths.append(directory / "modes.npz")
        return paths

    @classmethod
    def load(cls, directory: str | Path) -> "ModalResult":
        """Read a folder written by :meth:`save` (``modes.npz`` optional)."""
        directory = Path(directory)
        data = read_json(directory / "modes.json")
        if not isinstance(data, dict) or data.get("schema") != MODES_SCHEMA:
            raise InputError(str(directory / "modes.json"),
                             f"not a {MODES_SCHEMA} file (schema {data.get('schema')!r})"
                             if isinstance(data, dict) else f"not a {MODES_SCHEMA} file")
        rows = data.get("modes")
        if not isinstance(rows, list):
            raise InputError(f"{directory / 'modes.json'}: modes", "must be a list of mode rows")
        modes = [check_mode_row(row, f"{directory / 'modes.json'}: modes[{i}]")
                 for i, row in enumerate(rows)]
        shapes = {}
        npz = directory / "modes.npz"
        if npz.is_file():
            try:
                with np.load(npz, allow_pickle=False) as z:
                    for key in z.files:
                        bc, n = key.rsplit("|", 1)
                        shapes[(bc, int(n))] = z[key]
            except NPZ_ERRORS as exc:
                raise InputError(str(npz), f"cannot be read (truncated or damaged?): {exc}") from None
        check_modal_files(modes, shapes, str(directory))
        return cls(modes=modes, config=data.get("config", {}), shapes=shapes,
                   timings=dict(data.get("timings_s", {})))


def check_modal_files(modes: list[Mode], shapes: dict[tuple[str, int], np.ndarray],
                      where: str) -> None:
    """Refuse the arrays of a modes folder that later stages could not use (its rows are
    checked by :func:`check_mode_row` as they are read).

    Parameters
    ----------
    modes : list of Mode
        The rows of ``modes.json``.
    shapes : dict
        The arrays of ``modes.npz`` ((bc, harmonic) -> (ndof, k)); empty when it is absent.
    where : str
        The folder, named in a refusal.

    Raises
    ------
    InputError
        Naming the folder and the file: a shape array that is not finite, of another dof count
        than the others, or with fewer columns than the modes of its (support, harmonic).

    Examples
    --------
    >>> row = Mode("free-free", 0, 2, 10.0, "longitudinal", 1, {}, None, 0.0)
    >>> check_modal_files([row], {("free-free", 0): np.zeros((6, 1))}, "out/modes")
    Traceback (most recent call last):
    ...
    cavityrom.errors.InputError: out/modes/modes.npz: free-free|0 has 1 shapes, but modes.json lists mode 2 of it
    """
    if not shapes:
        return
    npz = f"{where}/modes.npz"
    rows = set()
    for key, X in shapes.items():
        if X.ndim != 2 or not np.issubdtype(X.dtype, np.floating) or not np.all(np.isfinite(X)):
            raise InputError(npz, f"{key[0]}|{key[1]}: must be a finite 2-D float array, got "
                                  f"shape {X.shape} of {X.dtype}")
        rows.add(X.shape[0])
    if len(rows) > 1:
        raise InputError(npz, f"its arrays have different dof counts {sorted(rows)}: not one mesh")
    for m in modes:
        X = shapes.get(m.key)
        if X is not None and X.shape[1] < m.index:
            raise InputError(npz, f"{m.bc}|{m.harmonic} has {X.shape[1]} shapes, but modes.json "
                                  f"lists mode {m.index} of it")
