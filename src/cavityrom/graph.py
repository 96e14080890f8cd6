"""The stage graph: every command, ``run`` and script computes its stages through here.

:func:`plan` decides which stages a target needs (its upstream, cut where the user gave an
earlier stage's files), :func:`check` runs every stage's ``check`` and the resource budget over
the stages that will compute, and :func:`execute` computes or reuses them, each in a folder
keyed by its hash. A command (:func:`run_command`) keeps its upstream stages in the shared
:class:`~cavityrom.cache.Cache` and writes its own stage's files into ``--out``; ``cavityrom run``
(:func:`cavityrom.pipeline.run_pipeline`) keeps every stage in ``OUT/<stage>/`` and publishes
them to the cache as well. A stage is computed the same way in both, so a command and ``run``
give the same numbers.

Each stage folder ends with a marker ``stage.json``: the stage's digest (its config part, its
options, its upstream digests and the package source) and a SHA-256 checksum of every file. A
folder is reused only when its marker matches and every file matches its checksum; a damaged
file makes the stage recompute, with a log line saying so. A stage is built in a temporary
folder and put in place whole, so a killed run leaves the previous files intact.

The run uses a second core where it can (``background``): a stage's files and figures are
written by a child process while the next stage computes, and the side stages
(:attr:`Stage.beside`) compute in child processes beside the main chain. Every number is the same
as in a one-after-the-other run: each stage runs the same code on the same inputs.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._io import read_json, write_json
from .cache import Cache
from .config import Config
from .errors import InputError
from .executor import BACKGROUND_NICENESS, Executor, SerialExecutor, Task, current, join_all, use
from .outdir import check_out_dir, output_lock
from .stage import MARKER, Stage, copy_stage_files, option_values, source_digest, stage_digest

__all__ = ["MARKER", "StageRecord", "Plan", "plan", "check", "estimate", "execute", "evaluate",
           "wanted_stages",
           "run_command",
           "apply_options", "digests", "Execution", "marker_problem", "copy_stage_files"]

logger = logging.getLogger(__name__)



@dataclass
class StageRecord:
    """What happened to one stage in a run."""

    name: str
    digest: str
    reused: bool
    elapsed_s: float
    folder: Path


@dataclass
class Plan:
    """The stages a target needs, in registry order, and what the user gave.

    Attributes
    ----------
    config : Config
        The config with the command's config aliases applied.
    stages : tuple of Stage
        Every stage to compute or reuse, upstream first (given stages excluded).
    options : dict
        Stage name -> every option of its command (the target's as given, the others' defaults).
    given : dict
        Stage name -> artifact loaded from files the user named (``--modes DIR``).
    given_digests : dict
        Stage name -> hash of those files.
    """

    config: Config
    stages: tuple[Stage, ...]
    options: dict[str, dict[str, Any]]
    given: dict[str, Any] = field(default_factory=dict)
    given_digests: dict[str, str] = field(default_factory=dict)

    def stage_options(self, name: str) -> dict[str, Any]:
        return self.options.get(name, {})

    def digests(self) -> dict[str, str]:
        """Stage name -> digest (the given stages' digests are the hashes of their files)."""
        out = dict(self.given_digests)
        for st in self.stages:
            out[st.name] = stage_digest(st, self.config, out, self.stage_options(st.name))
        return out


def digests(config: Config, stages: Sequence[Stage]) -> dict[str, str]:
    """Stage name -> digest for ``config`` with every stage's default options."""
    return Plan(config, tuple(stages), {st.name: option_values(st.options) for st in stages}).digests()


def _files_digest(path: Path) -> str:
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for p in files:
        h.update(p.relative_to(path).as_posix().encode() if p != path else b"")
        h.update(b"\0")
        h.update(_sha256(p).encode())
    return h.hexdigest()[:16]


def apply_options(stage: Stage, config: Config, given: Mapping[str, Any]) -> tuple[Config, dict[str, Any]]:
    """The config with ``stage``'s config-alias options applied, and every option's value.

    Parameters
    ----------
    stage : Stage
    config : Config
    given : mapping
        Option name -> value as the user gave it (None: not given).

    Returns
    -------
    (Config, dict)
        The config (aliases applied and validated by the config declaration, the refusal naming
        the option) and name -> value of every option (stage options checked, with defaults).
    """
    from .config import validate_value

    values = option_values(stage.options, given)
    for opt in stage.options:
        value = given.get(opt.name)
        if opt.is_stage_option:
            continue
        values[opt.name] = value
        if value is None or (opt.is_switch and value is False):
            continue
        if opt.part_of is not None and given.get(opt.part_of) is None:
            raise InputError(opt.cli_flag, f"goes with --{opt.part_of.replace('_', '-')}")
        if opt.check is not None:
            value = values[opt.name] = opt.check(value, opt.cli_flag)
        updates = ([(opt.key, value)] if opt.key is not None else []) + list(opt.sets)
        for key, item in updates:
            try:
                checked = validate_value(key, item, given=key == opt.key)  # its own value, not 0 = auto
                section, _, rest = key.partition(".")
                config = config.replace(**{section: _replace_key(getattr(config, section), rest,
                                                                 checked)})
            except InputError as exc:
                raise InputError(opt.cli_flag, exc.message) from None
    return config, values


def _replace_key(section: Any, dotted: str, value: Any) -> Any:
    import dataclasses

    head, _, rest = dotted.partition(".")
    if rest:
        return dataclasses.replace(section, **{head: _replace_key(getattr(section, head), rest, value)})
    return dataclasses.replace(section, **{head: value})


def _stages(stages: Sequence[Stage] | None) -> tuple[Stage, ...]:
    """``stages``, or the registry's when None."""
    if stages is None:
        from .registry import STAGES
        return tuple(STAGES)
    return tuple(stages)


def plan(config: Config, target: str | None = None, options: Mapping[str, Any] | None = None,
         stages: Sequence[Stage] | None = None) -> Plan:
    """The stages that ``target`` needs (all of ``stages`` when None), with its options applied.

    A given folder option (``--modes DIR``) loads that stage from the folder (checked by the
    stage's :attr:`~Stage.given`, the refusal naming the option) and cuts the graph above it.
    """
    stages = _stages(stages)
    by_name = {st.name: st for st in stages}
    seen: set[str] = set()
    for st in stages:
        if not set(st.upstream) | set(st.optional_upstream) <= seen:
            raise ValueError(f"stage {st.name!r} comes before its upstream {st.upstream}")
        seen.add(st.name)
    all_options = {st.name: option_values(st.options) for st in stages}
    given: dict[str, Any] = {}
    given_digests: dict[str, str] = {}
    if target is None:
        return Plan(config, stages, all_options)
    st = by_name[target]
    config, values = apply_options(st, config, options or {})
    all_options[target] = values
    for opt in st.options:
        path = values.get(opt.name)
        if opt.given is None or path is None:
            continue
        loader = by_name[opt.given].given
        if loader is None:
            raise ValueError(f"option {opt.name!r} names stage {opt.given!r}, which loads no given folder")
        p = Path(path)
        where = f"{opt.cli_flag} {p}"
        if not p.exists():
            raise InputError(opt.cli_flag, f"no such file or folder: {p}")
        try:
            given[opt.given] = loader(p, config, values)
        except InputError as exc:
            raise InputError(where if exc.parameter == str(p) else exc.parameter, exc.message) from None
        extra = [Path(values[o.name]) for o in st.options
                 if o.part_of == opt.name and values.get(o.name) is not None]
        given_digests[opt.given] = hashlib.sha256(
            "".join(_files_digest(q) for q in [p, *extra]).encode()).hexdigest()[:16]
    needed: set[str] = set()

    @functools.cache
    def fits() -> bool:
        """The budget of every stage (its estimate builds nothing): a config far too large is
        left to :func:`check` to refuse, before any stage's own (slower) checks run."""
        from .geometry.budget import check_budget

        try:
            check_budget(config, "plan", lambda c: [st.estimate(c, all_options[st.name])
                                                     for st in stages])
        except InputError:
            return False
        return True

    def refusal(name: str) -> InputError | None:
        """Why the checks of ``name`` and its upstream refuse this config (None: they pass)."""
        if name in given or not fits():
            return None
        st = by_name[name]
        try:
            if st.check is not None:
                st.check(config, all_options[name])
        except InputError as exc:
            return exc
        return next((r for u in st.upstream if (r := refusal(u)) is not None), None)

    def need(name: str) -> None:
        if name in needed or name in given:
            return
        needed.add(name)
        for u in by_name[name].upstream:
            need(u)
        for u in by_name[name].optional_upstream:   # left out where this config cannot have it
            why = refusal(u)
            if why is None:
                need(u)
            else:
                logger.info("stage %s: without the optional %s stage (%s)", name, u, why)

    need(target)
    return Plan(config, tuple(s for s in stages if s.name in needed),
                {n: v for n, v in all_options.items() if n in needed}, given, given_digests)


def wanted_stages(wants: Mapping[str, Any], stages: Sequence[Stage] | None = None) -> tuple[Stage, ...]:
    """The ``wants`` stages and their upstream (an optional one only when wanted too), in
    registry order: what :func:`evaluate` computes."""
    stages = _stages(stages)
    by_name = {st.name: st for st in stages}
    needed: set[str] = set()

    def need(name: str) -> None:
        if name not in needed:
            needed.add(name)
            st = by_name[name]
            for u in st.upstream + tuple(u for u in st.optional_upstream if u in wants):
                need(u)

    for name in wants:
        need(name)
    return tuple(st for st in stages if st.name in needed)


def evaluate(config: Config, wants: Mapping[str, Mapping[str, Any]],
             stages: Sequence[Stage] | None = None, memo: Any = None,
             memo_stages: tuple[str, ...] | None = None,
             given: Mapping[str, Any] | None = None) -> tuple[dict[str, Any], set]:
    """The artifacts of the wanted stages and their upstream, computed in memory (no files).

    What a study (a sweep sample) asks of the graph: each wanted stage with its options (e.g.
    the detuning figures without the re-solve check), its required upstream stages with their
    defaults, and an optional upstream only when it is wanted too.

    Parameters
    ----------
    config : Config
    wants : mapping
        Stage name -> options of that stage (the others take their defaults).
    stages : sequence of Stage, optional
        The registry (default :data:`cavityrom.registry.STAGES`).
    memo : mutable mapping, optional
        Digest -> artifact kept across calls (the caller bounds it): a stage whose digest is
        in it is not computed again (a worker meshes each geometry once).
    memo_stages : tuple of str, optional
        The stages kept in ``memo`` (default: every stage).
    given : mapping, optional
        Stage name -> artifact made elsewhere for this config (a calibration's geometry moved
        onto the sample's by :func:`cavityrom.geometry.morph.morph_mesh`): used as it is.

    Returns
    -------
    (dict, set)
        Stage name -> artifact, and the names of the stages served by ``memo``.
    """
    given = dict(given or {})
    chosen = tuple(st for st in wanted_stages(wants, stages) if st.name not in given)
    options = {st.name: option_values(st.options, wants.get(st.name)) for st in chosen}
    digests_: dict[str, str] = {name: "given" for name in given}
    artifacts: dict[str, Any] = dict(given)
    from_memo: set[str] = set()
    for st in chosen:
        present = {u: digests_[u] for u in st.upstream + st.optional_upstream if u in digests_}
        digest = stage_digest(st, config, present, options[st.name])
        digests_[st.name] = digest
        kept = memo is not None and (memo_stages is None or st.name in memo_stages)
        if kept and digest in memo:
            artifacts[st.name] = memo[digest]
            from_memo.add(st.name)
            continue
        inputs = {u: artifacts[u] for u in present}
        artifacts[st.name] = st.compute(inputs, st.part(config), options[st.name])
        if kept:
            memo[digest] = artifacts[st.name]
    return artifacts, from_memo


def check(the_plan: Plan, to_compute: Sequence[str] | None = None, label: str = "run") -> None:
    """Every check that can fail, before any work or file: each stage's ``check`` and the
    resource budget of the stages that will compute (all when ``to_compute`` is None)."""
    from .geometry.budget import check_budget

    names = None if to_compute is None else set(to_compute)
    estimated = [st for st in the_plan.stages if names is None or st.name in names]

    def estimate(config: Config):
        return [st.estimate(config, the_plan.stage_options(st.name)) for st in estimated]

    # the budget first: its estimate needs only the config (no geometry is built), so work far
    # too large is refused at once; then each stage's own checks
    check_budget(the_plan.config, label, estimate)
    for st in the_plan.stages:
        if st.check is not None:
            st.check(the_plan.config, the_plan.stage_options(st.name))


def estimate(the_plan: Plan, config: Config | None = None, label: str = "run"):
    """The combined estimate (:func:`cavityrom.geometry.budget.combine`) of every stage of
    ``the_plan`` (on ``config``, default the plan's): what :func:`check` holds to the budget."""
    from .geometry.budget import combine

    config = the_plan.config if config is None else config
    return combine([st.estimate(config, the_plan.stage_options(st.name)) for st in the_plan.stages],
                   label)


# ---------------------------------------------------------------------------- stage folders
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def marker_problem(folder: Path, digest: str) -> str | None:
    """None if ``folder`` holds a finished stage of ``digest`` with intact files, else why not."""
    marker = folder / MARKER
    if not marker.is_file():
        return "not computed yet"
    try:
        data = read_json(marker)
        files = data["files"]
        if data.get("digest") != digest:
            return "its inputs or the code changed"
        for name, checksum in files.items():
            path = folder / name
            if not path.is_file():
                return f"file {name} is missing"
            if _sha256(path) != checksum:
                return f"file {name} is damaged or was changed (checksum mismatch)"
    except (InputError, KeyError, TypeError, AttributeError):
        return "its marker is damaged"
    return None


def _cleanup(folder: Path) -> None:
    """Remove the temporary folders of a killed run; bring back an interrupted swap's old folder."""
    parent, name = folder.parent, folder.name
    for tmp in parent.glob(f".{name}.new-*"):
        shutil.rmtree(tmp, ignore_errors=True)
    for old in sorted(parent.glob(f".{name}.old-*")):
        if not folder.exists():
            os.replace(old, folder)
        else:
            shutil.rmtree(old, ignore_errors=True)


def _swap_in(tmp: Path, folder: Path) -> None:
    """Put ``tmp`` in place as ``folder`` (the old folder stays whole until that moment)."""
    old = folder.parent / f".{folder.name}.old-{os.getpid()}"
    if folder.exists():
        os.replace(folder, old)
    os.replace(tmp, folder)
    shutil.rmtree(old, ignore_errors=True)


def _link_tree(src: Path, dst: Path) -> None:
    """Copy the files of ``src`` into the empty ``dst`` as hard links (copies across disks)."""
    def link(a: str, b: str) -> None:
        try:
            os.link(a, b)
        except OSError:
            shutil.copy2(a, b)

    shutil.copytree(src, dst, copy_function=link, dirs_exist_ok=True)


@dataclass
class Execution:
    """Where the stages of one :func:`execute` live: their folders, and the shared cache.

    ``folders`` maps each stage to its folder (``OUT/<stage>`` for a run, a cache entry for a
    command); ``cache`` is the shared cache a run publishes to and fetches from (None: none).
    ``in_cache`` is True when the folders are the cache's own entries.
    """

    folders: dict[str, Path]
    cache: Cache | None = None
    in_cache: bool = False

    def own_cache(self) -> Cache:
        """The cache whose own entries the folders are (only when :attr:`in_cache`)."""
        if self.cache is None or not self.in_cache:
            raise RuntimeError("the folders are not a cache's own entries")
        return self.cache

    def install(self, tmp: Path, folder: Path) -> None:
        if self.in_cache:
            self.own_cache().install(tmp, folder)
        else:
            _swap_in(tmp, folder)

    def new_folder(self, folder: Path) -> Path:
        if self.in_cache:
            return self.own_cache().new_folder(folder)
        tmp = folder.parent / f".{folder.name}.new-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        return tmp

    def publish(self, folder: Path, name: str, digest: str) -> None:
        """A run's finished stage folder into the cache (hard links), for later commands."""
        if self.cache is None or self.in_cache:
            return
        entry = self.cache.entry(name, digest)
        if marker_problem(entry, digest) is None:
            return
        try:
            tmp = self.cache.new_folder(entry)
            _link_tree(folder, tmp)
            self.cache.install(tmp, entry)
        except OSError as exc:  # the cache is a convenience: a run never fails for it
            logger.warning("cache: could not publish %s (%s)", name, exc)

    def fetch(self, folder: Path, name: str, digest: str) -> bool:
        """Fill a run's stage folder from a matching cache entry (True if it did)."""
        if self.cache is None or self.in_cache:
            return False
        entry = self.cache.entry(name, digest)
        if marker_problem(entry, digest) is not None:
            return False
        tmp = self.new_folder(folder)
        _link_tree(entry, tmp)
        _swap_in(tmp, folder)
        self.cache.touch(entry)
        return True


def _write_stage(st: Stage, config: Config, options: Mapping[str, Any], artifact: Any, tmp: Path,
                 folder: Path, digest: str, t0: float, where: Execution) -> None:
    """Save ``artifact`` into ``tmp``, write the marker last, and put ``tmp`` in place."""
    st.save(artifact, tmp, options)
    files = {p.relative_to(tmp).as_posix(): _sha256(p) for p in sorted(tmp.rglob("*"))
             if p.is_file() and not p.name.startswith(".")}
    elapsed = time.perf_counter() - t0
    write_json(tmp / MARKER, {"stage": st.name, "digest": digest, "code": source_digest(),
                              "config": st.part(config).to_dict(),
                              "options": st.hashed_options(options),
                              "upstream": list(st.upstream), "elapsed_s": elapsed, "files": files,
                              "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
    where.install(tmp, folder)
    where.publish(folder, st.name, digest)
    logger.info("stage %s: done in %.1f s", st.name, elapsed)


class _Run:
    """One execution of a plan: the artifacts in memory, and the child processes still writing
    a stage's files or computing a side stage (:attr:`Stage.beside`)."""

    def __init__(self, the_plan: Plan, wanted: dict[str, str], problems: dict[str, str | None],
                 fork: bool, where: Execution):
        self.plan, self.config, self.wanted, self.problems = the_plan, the_plan.config, wanted, problems
        self.by_name = {st.name: st for st in the_plan.stages}
        self.fork, self.where = fork, where
        self.artifacts: dict[str, Any] = dict(the_plan.given)
        self.tasks: dict[str, Task] = {}
        self.load_s: dict[str, float] = {}

    def folder(self, name: str) -> Path:
        return self.where.folders[name]

    def _executor(self) -> Executor:
        """The run's executor (:func:`~cavityrom.executor.current`; serial without background)."""
        return current() if self.fork else SerialExecutor()

    def need(self, name: str) -> Any:
        """The artifact of stage ``name``, waiting for (and loading) a side stage's child."""
        if name not in self.artifacts:
            st = self.by_name[name]
            if name not in self.tasks:
                if self.problems[name] is None:
                    self.reuse(st)
                else:
                    self.launch(st)
            if name not in self.artifacts and self.tasks[name].early:
                self.artifacts[name] = self.tasks[name].early_result()   # as computed
            if name not in self.artifacts:
                self.tasks[name].join()
                t0 = time.perf_counter()
                self.artifacts[name] = st.load(self.folder(name), self.inputs(st))
                self.load_s[name] = time.perf_counter() - t0
        return self.artifacts[name]

    def inputs(self, st: Stage) -> dict[str, Any]:
        present = [u for u in st.optional_upstream if u in self.by_name or u in self.artifacts]
        return {u: self.need(u) for u in st.upstream + tuple(present)}

    def reuse(self, st: Stage) -> None:
        folder = self.folder(st.name)
        logger.info("stage %s: unchanged (hash %s), reusing %s", st.name, self.wanted[st.name],
                    folder)
        t0 = time.perf_counter()
        self.artifacts[st.name] = st.load(folder, self.inputs(st))
        self.load_s[st.name] = time.perf_counter() - t0
        if self.where.in_cache:
            self.where.own_cache().touch(folder)

    def _start(self, st: Stage, beside: bool):
        inputs, part = self.inputs(st), st.part(self.config)
        options = self.plan.stage_options(st.name)
        logger.info("stage %s: computing (%s) into %s%s", st.name, self.problems[st.name],
                    self.folder(st.name), ", beside the next stages" if beside else "")
        tmp, t0 = self.where.new_folder(self.folder(st.name)), time.perf_counter()
        args = (st, self.config, options, tmp, self.folder(st.name), self.wanted[st.name], t0,
                self.where)
        return inputs, part, options, args

    def launch(self, st: Stage) -> None:
        """Compute side stage ``st`` in the background (or here, when the executor is serial)."""
        executor = self._executor()
        if not executor.background:
            self.compute(st)
            return
        inputs, part, options, (st_, cfg, opts, tmp, folder, digest, t0, where) = self._start(st, True)
        awaited = any(st.name in other.upstream for other in self.by_name.values())

        def work(send=None) -> None:
            artifact = st.compute(inputs, part, options)
            if send is not None:   # a later stage waits for it: hand it over, then write
                send(artifact)
                os.nice(BACKGROUND_NICENESS)
            _write_stage(st_, cfg, opts, artifact, tmp, folder, digest, t0, where)

        self.tasks[st.name] = executor.spawn(work, f"stage {st.name}", early=awaited,
                                             niceness=0 if awaited else BACKGROUND_NICENESS)

    def compute(self, st: Stage) -> None:
        """Compute ``st`` here; write its files in the background while the next stage computes
        (or here, when the executor is serial)."""
        executor = self._executor()
        inputs, part, options, (st_, cfg, opts, tmp, folder, digest, t0, where) = self._start(st, False)
        with use(executor):   # the stage's own parallel work asks the same executor
            self.artifacts[st.name] = artifact = st.compute(inputs, part, options)
            args = (st_, cfg, opts, artifact, tmp, folder, digest, t0, where)
            self.tasks[st.name] = executor.spawn(lambda: _write_stage(*args), f"stage {st.name}",
                                                 niceness=BACKGROUND_NICENESS)

    def join(self, quiet: bool = False) -> None:
        """Wait for every background task; raise the first failure after all have ended (or,
        ``quiet``, only log it: another failure is on its way up, and the side stages still
        computing are stopped, while the writers of finished stages complete)."""
        if quiet:
            for name, task in self.tasks.items():
                if self.by_name[name].beside and name not in self.artifacts:
                    task.terminate()
        join_all(list(self.tasks.values()), quiet=quiet)

    def elapsed_s(self, name: str) -> float:
        if self.problems[name] is None:
            return self.load_s.get(name, 0.0)
        return float(read_json(self.folder(name) / MARKER)["elapsed_s"])


def execute(the_plan: Plan, where: Execution, force: bool = False, background: bool = True,
            label: str = "run", checked: bool = False,
            wanted: dict[str, str] | None = None) -> tuple[dict[str, Any], list[StageRecord]]:
    """Compute or reuse every stage of ``the_plan`` in its folder (see the module docstring).

    Checks first (:func:`check`: every stage's check, and the budget of the stages that will
    compute; ``checked``: the caller ran them), then the stages in order, side stages beside the
    others where forking is safe.

    Returns
    -------
    (dict, list of StageRecord)
        Stage name -> artifact (given ones included), and what happened to each stage.
    """
    stages = the_plan.stages
    wanted = the_plan.digests() if wanted is None else wanted   # a caller that named folders by them
    problems: dict[str, str | None] = {}
    for st in stages:
        folder = where.folders[st.name]
        if not where.in_cache:
            _cleanup(folder)
        problems[st.name] = "--force" if force else marker_problem(folder, wanted[st.name])
        if problems[st.name] is not None and problems[st.name] != "not computed yet":
            logger.info("stage %s: %s holds no usable result (%s)", st.name, folder,
                        problems[st.name])
    if not checked:
        check(the_plan, [n for n, p in problems.items() if p is not None], label)
    for st in stages:   # a run's folder filled from the shared cache counts as reused
        if problems[st.name] is not None and not force \
                and where.fetch(where.folders[st.name], st.name, wanted[st.name]):
            logger.info("stage %s: found in the cache (hash %s)", st.name, wanted[st.name])
            problems[st.name] = None
        elif problems[st.name] not in (None, "--force") and where.in_cache \
                and where.folders[st.name].exists():
            where.own_cache().discard_damaged(where.folders[st.name])
    run = _Run(the_plan, wanted, problems, background, where)
    try:
        for st in stages:
            for side in stages:  # side stages start as soon as their inputs are here
                if side.beside and problems[side.name] is not None \
                        and side.name not in run.tasks and side.name not in run.artifacts \
                        and all(u in run.artifacts for u in side.upstream + side.optional_upstream
                                if u in run.by_name):
                    run.launch(side)
            if st.name in run.tasks or st.name in run.artifacts:
                continue
            if problems[st.name] is None:
                run.reuse(st)
            elif st.beside:
                run.launch(st)
            else:
                run.compute(st)
        for st in stages:
            run.need(st.name)
    except BaseException:
        run.join(quiet=True)   # the finished stages' writers complete; then the failure
        raise
    run.join()
    records = [StageRecord(st.name, wanted[st.name], problems[st.name] is None,
                           run.elapsed_s(st.name), where.folders[st.name]) for st in stages]
    return run.artifacts, records


def _export(st: Stage, artifact: Any, folder: Path, out: Path, config: Config,
            options: Mapping[str, Any]) -> None:
    """Write the command's files into ``out``: built in a temporary folder inside it, then moved
    in file by file, so a failure leaves the previous files of ``out`` as they were."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{st.name}.new-", dir=out))
    try:
        if st.export is not None:
            st.export(artifact, folder, tmp, config, options)
        else:
            copy_stage_files(folder, tmp)
        for path in sorted(tmp.rglob("*")):
            if path.is_file():
                dest = out / path.relative_to(tmp)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def run_command(target: str, config: Config, options: Mapping[str, Any], out: str | Path,
                cache: Cache | None = None, force: bool = False, background: bool = True,
                stages: Sequence[Stage] | None = None) -> Any:
    """``cavityrom <command>``: compute or reuse ``target``'s upstream stages, then ``target``,
    and write its files into ``out``.

    Parameters
    ----------
    target : str
        The stage (its command).
    config : Config
    options : mapping
        The command's options (option name -> value, None when not given).
    out : str or Path
        The command's output folder.
    cache : Cache, optional
        Where the stages are kept (default :meth:`Cache.default`); None with ``no_cache`` is a
        temporary cache removed afterwards.
    force : bool
        Recompute every stage.
    background : bool
        Use the second core (as :func:`execute`).
    stages : sequence of Stage, optional
        The registry to plan on (default :data:`cavityrom.registry.STAGES`; a test registers a
        toy stage this way).

    Returns
    -------
    Any
        The target stage's artifact.
    """
    out = check_out_dir(out)
    the_plan = plan(config, target, options, stages)
    temporary = None
    if cache is None:
        temporary = tempfile.mkdtemp(prefix="cavityrom-cache-")
        cache = Cache(temporary)
    try:
        wanted = the_plan.digests()
        where = Execution({st.name: cache.entry(st.name, wanted[st.name]) for st in the_plan.stages},
                          cache, in_cache=True)
        artifacts, records = execute(the_plan, where, force=force, background=background,
                                     label=target, wanted=wanted)
        st = next(s for s in the_plan.stages if s.name == target)
        with output_lock(out):   # nothing is written into ``out`` before the work succeeded
            _export(st, artifacts[target], where.folders[target], out, the_plan.config,
                    the_plan.stage_options(target))
        reused = [r.name for r in records if r.reused]
        if reused:
            logger.info("reused from the cache %s: %s", cache.root, ", ".join(reused))
        logger.info("%s: files written to %s", target, out)
        return artifacts[target]
    finally:
        if temporary is not None:
            shutil.rmtree(temporary, ignore_errors=True)
