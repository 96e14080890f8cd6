"""The stage cache: finished stage folders keyed by their hash, shared by every command.

A stage's folder is keyed by its digest (:func:`cavityrom.stage.stage_digest`: its config part,
options, upstream digests and the package source), so an entry can never serve numbers of other
inputs or other code. ``cavityrom modes`` followed by ``cavityrom rom`` reuses the modes;
``cavityrom run`` publishes each stage it writes, so a later single command reuses it too.

Layout: ``<root>/<stage>-<digest>/`` holds the stage's files and, last, the marker ``stage.json``
with a SHA-256 checksum of every file (as a ``cavityrom run`` stage folder). An entry is built
in a temporary folder ``.<stage>-<digest>.new-<pid>`` and renamed into place in one step, and an
entry in place is never written again, so concurrent processes never see half an entry: the
first to finish installs it, the others discard their copy. A damaged entry (a checksum that
does not match) is moved aside and recomputed. A process killed mid-write leaves only its
temporary folder, which the next writer removes once its process is gone.

The root is ``--cache DIR``, else ``$CAVITYROM_CACHE``, else the user's cache folder
(:func:`platformdirs.user_cache_dir`); its size is bounded by ``$CAVITYROM_CACHE_MAX_GB``
(default :data:`DEFAULT_MAX_GB`): after a write, the least recently used entries beyond the bound
are removed (never one used in the last :data:`KEEP_RECENT_S` seconds).

Examples
--------
>>> import tempfile
>>> cache = Cache(tempfile.mkdtemp())
>>> cache.entry("modes", "0123456789abcdef").name
'modes-0123456789abcdef'
>>> cache.info()["entries"]
0
"""

from __future__ import annotations

import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

__all__ = ["Cache", "default_cache_root", "DEFAULT_MAX_GB", "KEEP_RECENT_S", "ENV_ROOT",
           "ENV_MAX_GB"]

logger = logging.getLogger(__name__)

#: environment variables that move the cache and bound its size
ENV_ROOT, ENV_MAX_GB = "CAVITYROM_CACHE", "CAVITYROM_CACHE_MAX_GB"
#: size bound of the cache, GB, when ``$CAVITYROM_CACHE_MAX_GB`` is not set
DEFAULT_MAX_GB = 5.0
#: an entry used this recently is never evicted (another process may be reading it)
KEEP_RECENT_S = 600.0
_MARKER = "stage.json"


def default_cache_root() -> Path:
    """``$CAVITYROM_CACHE``, else the user's cache folder for cavityrom (platformdirs)."""
    env = os.environ.get(ENV_ROOT, "").strip()
    if env:
        return Path(env).expanduser()
    try:
        from platformdirs import user_cache_dir
    except ImportError:  # pragma: no cover - platformdirs is a dependency
        return Path.home() / ".cache" / "cavityrom"
    return Path(user_cache_dir("cavityrom", appauthor=False))


def _max_gb() -> float:
    text = os.environ.get(ENV_MAX_GB, "").strip()
    if not text:
        return DEFAULT_MAX_GB
    try:
        value = float(text)
    except ValueError:
        raise InputError(ENV_MAX_GB, f"must be a number of GB > 0, got {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise InputError(ENV_MAX_GB, f"must be a number of GB > 0, got {text!r}")
    return value


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - another user's process
        return True
    return True


def _size_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


@dataclass(frozen=True)
class Cache:
    """A content-addressed folder of finished stages (see the module docstring).

    Parameters
    ----------
    root : str or Path
        The cache folder (created on first write).
    max_gb : float, optional
        Size bound (default ``$CAVITYROM_CACHE_MAX_GB`` or :data:`DEFAULT_MAX_GB`).
    """

    root: Path
    max_gb: float | None = None

    def __init__(self, root: str | Path, max_gb: float | None = None):
        object.__setattr__(self, "root", Path(root).expanduser())
        object.__setattr__(self, "max_gb", max_gb)

    @classmethod
    def default(cls) -> "Cache":
        """The cache at :func:`default_cache_root`."""
        return cls(default_cache_root())

    def check(self, parameter: str = "--cache") -> "Cache":
        """Refuse a root that cannot hold a cache (a file, or under one), before any work."""
        from .outdir import check_out_dir

        check_out_dir(self.root, parameter)
        _max_gb() if self.max_gb is None else self.max_gb
        return self

    def entry(self, stage: str, digest: str) -> Path:
        """The folder of stage ``stage`` with hash ``digest`` (it may not exist yet)."""
        return self.root / f"{stage}-{digest}"

    def new_folder(self, entry: Path) -> Path:
        """A fresh temporary folder to build ``entry`` in (:meth:`install` puts it in place);
        stale temporary folders of processes that are gone are removed first."""
        self.root.mkdir(parents=True, exist_ok=True)
        for tmp in self.root.glob(f".{entry.name}.new-*"):
            pid = tmp.name.rsplit("-", 1)[-1]
            if pid.isdigit() and not _pid_alive(int(pid)):
                shutil.rmtree(tmp, ignore_errors=True)
        tmp = self.root / f".{entry.name}.new-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        return tmp

    def install(self, tmp: Path, entry: Path) -> None:
        """Rename the finished ``tmp`` into place as ``entry``; if another process installed
        the same entry first, keep that one (the same inputs and code give the same files)."""
        if entry.exists():
            self.discard_damaged(entry)
        try:
            os.rename(tmp, entry)
        except OSError:
            if not entry.is_dir():
                raise
            shutil.rmtree(tmp, ignore_errors=True)   # another process was first
            logger.debug("cache: %s was installed by another process", entry.name)
        self.evict()

    def discard_damaged(self, entry: Path) -> None:
        """Move a damaged entry out of the way (renamed first, so readers never see it half
        removed), then remove it."""
        trash = self.root / f".{entry.name}.damaged-{os.getpid()}-{time.monotonic_ns()}"
        try:
            os.rename(entry, trash)
        except OSError:
            return
        shutil.rmtree(trash, ignore_errors=True)

    def touch(self, entry: Path) -> None:
        """Mark ``entry`` as just used (least-recently-used eviction reads the marker's time)."""
        try:
            os.utime(entry / _MARKER)
        except OSError:
            pass

    def entries(self) -> list[Path]:
        """Every installed entry, least recently used first."""
        if not self.root.is_dir():
            return []
        found = [p for p in self.root.iterdir()
                 if p.is_dir() and not p.name.startswith(".") and (p / _MARKER).is_file()]
        return sorted(found, key=lambda p: ((p / _MARKER).stat().st_mtime, p.name))

    def evict(self) -> list[Path]:
        """Remove the least recently used entries while the cache exceeds its size bound."""
        bound = (self.max_gb if self.max_gb is not None else _max_gb()) * 1e9
        entries = self.entries()
        sizes = {p: _size_bytes(p) for p in entries}
        total = sum(sizes.values())
        removed = []
        now = time.time()
        for p in entries:
            if total <= bound:
                break
            if now - (p / _MARKER).stat().st_mtime < KEEP_RECENT_S:
                continue
            self.discard_damaged(p)
            total -= sizes[p]
            removed.append(p)
        if removed:
            logger.info("cache: removed %d least recently used entries (bound %.3g GB)",
                        len(removed), bound / 1e9)
        return removed

    def info(self) -> dict:
        """Root, number of entries, size and entries per stage (``cavityrom cache info``)."""
        entries = self.entries()
        per_stage: dict[str, int] = {}
        for p in entries:
            per_stage[p.name.rsplit("-", 1)[0]] = per_stage.get(p.name.rsplit("-", 1)[0], 0) + 1
        return {"root": str(self.root), "entries": len(entries),
                "size_gb": round(sum(_size_bytes(p) for p in entries) / 1e9, 6),
                "max_gb": self.max_gb if self.max_gb is not None else _max_gb(),
                "stages": dict(sorted(per_stage.items()))}

    def clear(self) -> int:
        """Remove every entry (and leftover temporary folders); the number of entries removed."""
        if not self.root.is_dir():
            return 0
        n = 0
        for p in self.root.iterdir():
            if p.is_dir() and not p.name.startswith("."):
                n += 1
                self.discard_damaged(p)
            elif p.is_dir() and ".new-" in p.name:
                pid = p.name.rsplit("-", 1)[-1]
                if pid.isdigit() and not _pid_alive(int(pid)):
                    shutil.rmtree(p, ignore_errors=True)
        return n
