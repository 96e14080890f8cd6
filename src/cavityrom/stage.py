"""The stage protocol: one object per stage, declaring what it reads, and its hash.

A :class:`Stage` names its upstream stages and the config sections or keys it reads, and
provides ``compute(inputs, part) -> artifact``, ``save(artifact, folder)``,
``load(folder, inputs) -> artifact`` and ``report(artifact, folder) -> [Section]``. The pipeline
hands ``compute`` a :class:`ConfigPart` holding only the declared sections and keys (reading
anything else raises :class:`UndeclaredRead`) and the artifacts of the declared upstream stages
only. The stage's digest (:func:`stage_digest`) covers exactly that part, the upstream digests
and a hash of the package's source files, so a stage cannot read a value its hash does not cover.

Examples
--------
>>> from cavityrom.config import default_config
>>> part = ConfigPart(default_config(), ("mesh", "material.density_kg_m3"))
>>> part.material.density_kg_m3
8570.0
>>> part.to_dict()
{'mesh': {'size_mm': 1.4}, 'material': {'density_kg_m3': 8570.0}}
>>> part.material.youngs_modulus_gpa
Traceback (most recent call last):
...
cavityrom.stage.UndeclaredRead: config key 'material.youngs_modulus_gpa' is not declared by this stage (declared: mesh, material.density_kg_m3)
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import Config

__all__ = ["Stage", "ConfigPart", "UndeclaredRead", "source_digest", "stage_digest", "section_dict"]


class UndeclaredRead(AttributeError):
    """A stage read a config section or key that it did not declare (a programming error)."""


class _PartialSection:
    """Read-only view of some keys of one config section."""

    def __init__(self, section: Any, keys: frozenset[str], name: str, declared: str):
        object.__setattr__(self, "_section", section)
        object.__setattr__(self, "_keys", keys)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_declared", declared)

    def __getattr__(self, key: str) -> Any:
        if key.startswith("__"):
            raise AttributeError(key)
        if key not in self._keys:
            raise UndeclaredRead(f"config key '{self._name}.{key}' is not declared by this stage "
                                 f"(declared: {self._declared})")
        return getattr(self._section, key)

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("a config part is read-only")


def section_dict(value: Any) -> Any:
    """A config section (dataclass) or value as plain JSON types (lists for tuples)."""
    return json.loads(json.dumps(dataclasses.asdict(value))) if dataclasses.is_dataclass(value) \
        else json.loads(json.dumps(value))


class ConfigPart:
    """The sections and keys of a :class:`~cavityrom.config.Config` that one stage declared.

    Parameters
    ----------
    config : Config
        The whole validated configuration.
    reads : tuple of str
        Section names (``"material"``) or ``"section.key"`` items (``"rom.bc"``).

    Attribute access mirrors ``Config`` (``part.material.density_kg_m3``); anything not
    declared raises :class:`UndeclaredRead`. :meth:`to_dict` is what the stage's hash covers.
    """

    def __init__(self, config: Config, reads: tuple[str, ...]):
        sections: dict[str, frozenset[str] | None] = {}
        for item in reads:
            name, _, key = item.partition(".")
            if not hasattr(config, name):
                raise ValueError(f"stage declares unknown config section {name!r}")
            if not key:
                sections[name] = None
            elif sections.get(name, frozenset()) is not None:
                if not hasattr(getattr(config, name), key):
                    raise ValueError(f"stage declares unknown config key {item!r}")
                sections[name] = frozenset(sections.get(name) or ()) | {key}
        self._config = config
        self._reads = tuple(reads)
        self._sections = sections

    @property
    def reads(self) -> tuple[str, ...]:
        return self._reads

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        if name not in self._sections:
            raise UndeclaredRead(f"config section '{name}' is not declared by this stage "
                                 f"(declared: {', '.join(self._reads) or 'none'})")
        keys = self._sections[name]
        section = getattr(self._config, name)
        if keys is None:
            return section
        return _PartialSection(section, keys, name, ", ".join(self._reads))

    def to_dict(self) -> dict[str, Any]:
        """The declared values as plain JSON types, as the stage's hash and provenance see them."""
        out: dict[str, Any] = {}
        for name, keys in self._sections.items():
            full = section_dict(getattr(self._config, name))
            out[name] = full if keys is None else {k: full[k] for k in sorted(keys)}
        return out

    def replace(self, **sections: Any) -> "ConfigPart":
        """A part over a copy of the config with whole declared sections replaced (validated)."""
        for name in sections:
            if self._sections.get(name, ()) is not None:
                raise UndeclaredRead(f"config section '{name}' is not wholly declared by this stage")
        return ConfigPart(self._config.replace(**sections), self._reads)

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]

    def __repr__(self) -> str:
        return f"ConfigPart({', '.join(self._reads)})"


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """Hash of every source and data file of the installed cavityrom package (the code version)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.is_file() and path.suffix in {".py", ".toml", ".json", ".csv"} \
                and "__pycache__" not in path.parts:
            h.update(path.relative_to(root).as_posix().encode())
            h.update(b"\0")
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline (see the module docstring).

    Attributes
    ----------
    name : str
        Folder name under ``--out`` and key of its artifact.
    title : str
        Report section title.
    reads : tuple of str
        Config sections (``"material"``) or keys (``"rom.bc"``) that ``compute`` reads.
    upstream : tuple of str
        Stages whose artifacts ``compute`` takes (``inputs[name]``).
    compute : callable
        ``compute(inputs, part) -> artifact``.
    save : callable
        ``save(artifact, folder)``: writes every file of the stage into ``folder``.
    load : callable
        ``load(folder, inputs) -> artifact`` from the files of :attr:`save`.
    report : callable
        ``report(artifact, folder) -> list of Section`` for the run report, from the artifact.
    check : callable, optional
        ``check(part)``: every input check of the stage that can fail, fast, run before any
        stage computes (raises :class:`~cavityrom.errors.InputError`).
    beside : bool
        A side branch of the data flow: the stages that follow do not wait for it (rf beside
        modes, table2 beside detuning and rom), so the pipeline may compute it in a child
        process beside them (:func:`cavityrom.pipeline.run_pipeline`). Its numbers are the same
        either way.
    """

    name: str
    title: str
    reads: tuple[str, ...]
    upstream: tuple[str, ...]
    compute: Callable[[Mapping[str, Any], ConfigPart], Any]
    save: Callable[[Any, Path], Any]
    load: Callable[[Path, Mapping[str, Any]], Any]
    report: Callable[[Any, Path], list]
    check: Callable[[ConfigPart], None] | None = None
    beside: bool = False

    def part(self, config: Config) -> ConfigPart:
        """The config part this stage declared."""
        return ConfigPart(config, self.reads)


def stage_digest(stage: Stage, config: Config, upstream_digests: Mapping[str, str]) -> str:
    """Hash of the stage's config part, its upstream stages' digests and the package source."""
    text = json.dumps({"stage": stage.name, "config": stage.part(config).to_dict(),
                       "upstream": {u: upstream_digests[u] for u in stage.upstream},
                       "code": source_digest()}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
