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
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .config import Config

__all__ = ["Stage", "Option", "ConfigPart", "UndeclaredRead", "source_digest", "stage_digest",
           "section_dict", "option_values", "copy_stage_files", "MARKER"]


#: the marker file of a finished stage folder (:mod:`cavityrom.graph`)
MARKER = "stage.json"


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
class Option:
    """One option of a stage's command (``cavityrom <command> --name VALUE``), typed and bounded.

    An option is one of three kinds:

    - ``key`` set: an alias of that config key (``--bc`` of ``rom`` is ``rom.bc``): its value is
      checked by the config declaration and applied to the config, so the stage's hash covers
      it through its config part;
    - ``given`` set: the path of an earlier stage's files (``--modes DIR`` is the modes stage):
      that stage is loaded from the path (:attr:`Stage.given`) instead of being computed;
    - neither: a stage option, handed to ``compute`` as ``options[name]`` and covered by the
      stage's hash (:func:`stage_digest`); ``cavityrom run`` uses the defaults.

    Attributes
    ----------
    name : str
        Python name (``check_frequencies``); the flag is ``--check-frequencies``, or ``flag``.
    help : str
        One line for ``--help``.
    type : callable
        Converts the command-line text (``int``, ``float``, ``str``); ``bool`` makes a switch.
    default : object
        Value when the option is not given (a switch: False).
    flag : str, optional
        The flag, when it is not ``--`` + the name with dashes (``--no-check`` for ``check``: a
        switch whose flag starts with ``--no-`` sets the value False, its default being True).
    check : callable, optional
        ``check(value, flag) -> value``: refuses a bad value with an InputError naming ``flag``.
    choices : tuple, optional
        The allowed values.
    metavar : str, optional
    key, given : str, optional
        See above.
    sets : tuple of (str, object)
        Config keys and values applied whenever the option is given (``--modes K`` of ``rom``
        also sets ``rom.fmax_hz = 0``; the switch ``--no-static-correction`` sets
        ``rom.static_correction = false``).
    part_of : str, optional
        A file that goes with the given-folder option of this name (``--full-rom`` with
        ``--rom``): its contents are hashed with that option's, and it is refused without it.
    repeat : bool
        The option may be given more than once (a tuple of values).
    hashed : bool
        A stage option that changes the stage's files (default). False for options that only
        choose what the command writes into ``--out`` (e.g. an extra copy of a file).
    """

    name: str
    help: str
    type: Callable[[str], Any] = str
    default: Any = None
    flag: str | None = None
    check: Callable[[Any, str], Any] | None = None
    choices: tuple | None = None
    metavar: str | None = None
    key: str | None = None
    given: str | None = None
    sets: tuple[tuple[str, Any], ...] = ()
    part_of: str | None = None
    repeat: bool = False
    hashed: bool = True

    @property
    def cli_flag(self) -> str:
        return self.flag or "--" + self.name.replace("_", "-")

    @property
    def is_switch(self) -> bool:
        return self.type is bool

    @property
    def is_stage_option(self) -> bool:
        """A value handed to ``compute`` (neither a config alias nor a given folder)."""
        return self.key is None and self.given is None and not self.sets and self.part_of is None


def option_values(options: tuple[Option, ...], given: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The stage options' values: ``given`` (checked) over the defaults.

    Parameters
    ----------
    options : tuple of Option
        A stage's :attr:`Stage.options`.
    given : mapping, optional
        Option name -> value as the user gave it (None or absent: the default).

    Returns
    -------
    dict
        Name -> value of every stage option (config aliases and given folders excluded).
    """
    given = dict(given or {})
    out: dict[str, Any] = {}
    for opt in options:
        if not opt.is_stage_option:
            continue
        value = given.get(opt.name)
        if value is None:
            out[opt.name] = opt.default
            continue
        if opt.choices is not None and value not in opt.choices:
            from .errors import InputError

            raise InputError(opt.cli_flag, f"must be one of {', '.join(map(str, opt.choices))}, "
                                           f"got {value!r}")
        out[opt.name] = opt.check(value, opt.cli_flag) if opt.check is not None else value
    return out


def copy_stage_files(folder: Path, out: Path, sub: str = "") -> None:
    """Copy the files of a finished stage folder (or its subfolder ``sub``) into ``out``, the
    marker excepted: what a command whose files are its stage's files writes."""
    src = folder / sub if sub else folder
    for path in sorted(src.rglob("*")):
        if path.is_file() and path.name != MARKER and not path.name.startswith("."):
            dest = out / path.relative_to(src)
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, dest)


def _no_estimate(config: Config, options: Mapping[str, Any]) -> None:
    return None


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
        ``compute(inputs, part, options) -> artifact``; ``options`` holds the values of the
        stage options (:func:`option_values`).
    save : callable
        ``save(artifact, folder, options)``: writes every file of the stage into ``folder``.
    load : callable
        ``load(folder, inputs) -> artifact`` from the files of :attr:`save`.
    report : callable
        ``report(artifact, folder) -> list of Section`` for the run report, from the artifact.
    check : callable, optional
        ``check(config, options)``: every input check of the stage that can fail, fast, run
        before any stage computes (raises :class:`~cavityrom.errors.InputError`). ``options``
        holds every option of the stage's command (its given folders and config aliases too).
    estimate : callable
        ``estimate(config, options) -> WorkEstimate or None``: the stage's share of the
        resource budget (:mod:`cavityrom.budget`); None for work too small to count.
    options : tuple of Option
        The options of the stage's command.
    command, help : str, optional
        The stage's command (``cavityrom <command>``) and its one line of help; None: no command.
    export : callable, optional
        ``export(artifact, folder, out, config, options)``: what the command writes into
        ``out``, from the artifact or the finished stage ``folder`` (default: a copy of the
        folder's files).
    given : callable, optional
        ``given(path, config, options) -> artifact``: the stage's artifact from files a user
        names (``--modes DIR``), validated, for the commands that take it instead of computing
        it; ``options`` are the command's (with the files that go with it, :attr:`Option.part_of`).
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
    compute: Callable[[Mapping[str, Any], ConfigPart, Mapping[str, Any]], Any]
    save: Callable[[Any, Path, Mapping[str, Any]], Any]
    load: Callable[[Path, Mapping[str, Any]], Any]
    report: Callable[[Any, Path], list]
    check: Callable[[Config, Mapping[str, Any]], None] | None = None
    estimate: Callable[[Config, Mapping[str, Any]], Any] = _no_estimate
    options: tuple[Option, ...] = ()
    command: str | None = None
    help: str = ""
    export: Callable[[Any, Path, Path, Config, Mapping[str, Any]], Any] | None = None
    given: Callable[[Path, Config, Mapping[str, Any]], Any] | None = None
    beside: bool = False

    def part(self, config: Config) -> ConfigPart:
        """The config part this stage declared."""
        return ConfigPart(config, self.reads)

    def option(self, name: str) -> Option:
        """The option called ``name``."""
        for opt in self.options:
            if opt.name == name:
                return opt
        raise KeyError(name)

    def hashed_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """The stage options that its hash covers, as plain JSON types."""
        return json.loads(json.dumps({o.name: options.get(o.name, o.default) for o in self.options
                                      if o.is_stage_option and o.hashed}))


def stage_digest(stage: Stage, config: Config, upstream_digests: Mapping[str, str],
                 options: Mapping[str, Any] | None = None) -> str:
    """Hash of the stage's config part, its stage options, its upstream stages' digests and the
    package source: everything ``compute`` reads, by construction."""
    record = {"stage": stage.name, "config": stage.part(config).to_dict(),
              "upstream": {u: upstream_digests[u] for u in stage.upstream},
              "code": source_digest()}
    hashed = stage.hashed_options(options or {})
    if hashed:
        record["options"] = hashed
    text = json.dumps(record, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
