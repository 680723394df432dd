"""Output folders, the one rule of every command (docs/safety.md): what may be replaced, where files
go, the fallback, cleanup.

A folder written by stewart is one of the KINDS (a run's report, a frequency response, a tune, a
sweep, a qualification, an OMCT): it holds its marker file, a JSON object whose "schema" names the kind,
and nothing but the kind's own files. Only such a folder, of the same kind, is ever replaced or continued.

- `check_output_folder(out, overwrite=..., kind=...)` before any work: the name is usable (not
  `.`, `..` or the current folder or one above it, at most MAX_NAME_BYTES), no parent is a file,
  the nearest existing parent lets us create folders, and an existing `out` is accepted only with
  overwrite=True and only when it is a folder of `kind` written by stewart (`is_stewart_folder`).
- `write_atomically(out, write, overwrite=..., kind=...)`: `write(tmp)` fills a hidden sibling
  `.NAME.partial-PID-XXXXXXXX`, which is renamed into place; the temporary folder is removed on
  every exit path (exceptions, KeyboardInterrupt, SystemExit); an old folder is moved to
  `.NAME.old-PID-XXXXXXXX` for the swap and removed after it. A symlinked `out` is replaced at its
  target (the link stays valid, no link is left behind). Stale temporary folders of killed
  commands (their PID no longer runs) in the same parent are removed, whatever their name, and an
  interrupted swap is undone.
- `with_fallback(out, attempt)`: when `out` cannot be written, the same data go to
  `fallback_dir(out)` (a sibling `NAME-recovered-STAMP`, else the system's temporary folder).
- `WorkFolder(out)`: a folder that a command fills while it works (a tune's study, a sweep's
  parts); removed again when the command fails or is stopped before it kept anything.
"""

from __future__ import annotations

import datetime as _dt
import fnmatch
import json
import os
import re
import shutil
import tempfile
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from stewart.core.errors import ConfigError

__all__ = [
    "FREQRESP",
    "KINDS",
    "MAX_NAME_BYTES",
    "OMCT",
    "PLANT_TUNE",
    "QUALIFY",
    "REPORT",
    "REPORT_FILES",
    "SCHEMA",
    "SWEEP",
    "TUNE",
    "FolderKind",
    "OutputFolderError",
    "WorkFolder",
    "check_output_folder",
    "clean_stale",
    "fallback_dir",
    "is_report_folder",
    "is_stewart_folder",
    "temp_name",
    "with_fallback",
    "write_atomically",
]

MAX_NAME_BYTES = 200  # the folder's name; its temporary sibling adds ~26 characters (limit 255)
MAX_PATH_BYTES = 4000
MAX_MARKER_BYTES = 64 * 2**20
_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<kind>partial|old|stream)-(?P<pid>\d+)-[0-9a-f]{8}$")
_LEGACY_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<kind>partial|old)-[0-9a-f]{8}$")
_LEGACY_AGE_S = 3600.0


@dataclass(frozen=True)
class FolderKind:
    """What a folder of one command holds: its marker file (JSON with "schema": schema), the names
    (fnmatch patterns) of its files and of its subfolders with the patterns of their files."""

    label: str
    marker: str
    schema: str
    files: tuple[str, ...]
    folders: tuple[tuple[str, tuple[str, ...]], ...] = ()

    def holds(self, name: str) -> bool:
        return any(fnmatch.fnmatchcase(name, pattern) for pattern in self.files)


REPORT = FolderKind("report", "report.json", "stewart.report/1",
                    ("report.json", "report.md", "timeseries.npz", "scenario.toml", "video.mp4", "MUJOCO_LOG.TXT"),
                    (("figures", ("*.png",)),))
FREQRESP = FolderKind("frequency-response", "freqresp.json", "stewart.freqresp/1",
                      ("freqresp.json", "report.md", "bode_*.png", "MUJOCO_LOG.TXT"))
TUNE = FolderKind("tune", "tune.json", "stewart.tune/1",
                  ("tune.json", "params.toml", "study.sqlite3", "study.sqlite3-journal", "study.sqlite3-wal",
                   "study.sqlite3-shm", "MUJOCO_LOG.TXT", ".*.tmp-*"))
PLANT_TUNE = FolderKind("tune over plants", "tune.json", "stewart.plant-tune/1",
                        ("tune.json", "params.toml", "sweep_params.toml", "study.sqlite3", "study.sqlite3-journal",
                         "study.sqlite3-wal", "study.sqlite3-shm", "MUJOCO_LOG.TXT", ".*.tmp-*"))
SWEEP = FolderKind("sweep", "sweep.json", "stewart.sweep/1",
                   ("sweep.json", "sweep.toml", "results.parquet", "summary.json", "report.md", ".*.tmp-*",
                    "*.damaged"),
                   (("figures", ("*.png",)), ("parts", ("part-*.parquet", ".*.tmp-*")), (".dask-scratch", ("*",))))
QUALIFY = FolderKind("qualification", "qualify.json", "stewart.qualify/1",
                     ("qualify.json", "report.md", "df_*.png", "noise.png", "MUJOCO_LOG.TXT"))
OMCT = FolderKind("OMCT", "omct.json", "stewart.omct/1", ("omct.json", "report.md", "omct_*.png", "MUJOCO_LOG.TXT"))
KINDS = (REPORT, FREQRESP, TUNE, PLANT_TUNE, SWEEP, QUALIFY, OMCT)
SCHEMA = REPORT.schema
# What a report folder may hold: the writer's files, the video (`stewart render`) and MuJoCo's log.
REPORT_FILES = frozenset(REPORT.files) | {"figures"}


class OutputFolderError(ConfigError):
    """The output folder cannot be used (exit code 2 before a run; after it, the fallback)."""


def _marker_schema(path: Path, kind: FolderKind) -> str | None:
    """The "schema" of `path`'s marker file, or None when it has none readable."""
    marker = path / kind.marker
    try:
        if marker.is_symlink() or not marker.is_file() or marker.stat().st_size > MAX_MARKER_BYTES:
            return None
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    return data.get("schema") if isinstance(data, dict) and isinstance(data.get("schema"), str) else None


def is_stewart_folder(path: str | os.PathLike, kind: FolderKind = REPORT) -> tuple[bool, str]:
    """(True, "") when `path` is a folder of `kind` written by this program: its marker file has
    the kind's schema and it holds nothing but the kind's files; else (False, why)."""
    p = Path(path)
    if not p.is_dir():
        return False, "is not a folder"
    schema = _marker_schema(p, kind)
    if schema != kind.schema:
        other = next((k for k in KINDS if k is not kind and _marker_schema(p, k) == k.schema), None)
        if other is not None:
            return False, f"is a {other.label} folder of stewart, not a {kind.label} folder"
        if not (p / kind.marker).exists():
            return False, f"holds no {kind.marker}"
        return False, f"has a {kind.marker} that is not stewart's (no schema {kind.schema!r})"
    subfolders = dict(kind.folders)
    try:
        others = []
        for name in sorted(os.listdir(p)):
            entry = p / name
            if entry.is_symlink():
                return False, "holds symbolic links stewart does not write"
            if name in subfolders and entry.is_dir():
                patterns = subfolders[name]
                others += [f"{name}/{n}" for n in sorted(os.listdir(entry))
                           if not any(fnmatch.fnmatchcase(n, pat) for pat in patterns)
                           or (entry / n).is_symlink() or ("*" not in patterns and not (entry / n).is_file())]
            elif not kind.holds(name) or not entry.is_file():
                others.append(name)
    except OSError as exc:
        return False, f"cannot be listed ({exc.strerror})"
    if others:
        shown = ", ".join(n[:40] for n in others[:3]) + (", ..." if len(others) > 3 else "")
        return False, f"holds files stewart did not write ({shown})"
    return True, ""


def is_report_folder(path: str | os.PathLike) -> tuple[bool, str]:
    """is_stewart_folder(path, REPORT): a run's report folder written by stewart."""
    return is_stewart_folder(path, REPORT)


def _target(out: Path) -> Path:
    """The folder a write replaces: a symlink's target, else `out` itself (absolute)."""
    out = Path(os.path.abspath(out))
    if out.is_symlink():
        return out.resolve()
    return out


def check_output_folder(out: str | os.PathLike, *, overwrite: bool, option: str = "--out",
                        kind: FolderKind = REPORT, flag: str = "--overwrite") -> Path:
    """Refuse (OutputFolderError) an output folder that could not be written or must not be
    replaced; returns the folder that will be written (a symlink's target). An existing folder is
    accepted only with overwrite=True (the command's `flag`) and when it is a folder of `kind`."""
    raw = Path(out)
    label = f"{option} {raw}"
    if str(raw) in ("", ".", "..") or raw.name in ("", ".", ".."):
        raise OutputFolderError(f"{label} is not a folder name; give a new folder, e.g. {option} runs/my_run")
    if "\x00" in str(raw):
        raise OutputFolderError(f"{option} holds a NUL character; give a plain folder name")
    try:
        name_bytes = len(os.fsencode(raw.name))
        path_bytes = len(os.fsencode(os.path.abspath(raw)))
    except (UnicodeError, ValueError):
        raise OutputFolderError(f"{option}: the name cannot be encoded for this file system; use plain characters") \
            from None
    if name_bytes > MAX_NAME_BYTES:
        raise OutputFolderError(f"{option}: the folder name is {name_bytes} bytes long, above the limit of "
                                f"{MAX_NAME_BYTES}; give a shorter name")
    if path_bytes > MAX_PATH_BYTES:
        raise OutputFolderError(f"{option}: the path is {path_bytes} bytes long; give a shorter path")
    target = _target(raw)
    cwd = Path.cwd().resolve()
    real = target.resolve() if target.exists() else target
    if real == cwd or real in cwd.parents:
        raise OutputFolderError(f"{label} is the current folder or one above it; give a new folder below it")
    # Not inside a file; the nearest existing parent must take new folders.
    ancestor = target.parent
    while not ancestor.exists() and not ancestor.is_symlink():
        if ancestor == ancestor.parent:
            break
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputFolderError(f"{label}: {ancestor} is a file, not a folder, so nothing can be made inside it; "
                                "give a path below a folder")
    try:
        probe = tempfile.mkdtemp(prefix=".stewart-probe-", dir=ancestor)
        os.rmdir(probe)
    except OSError as exc:
        raise OutputFolderError(f"{label}: cannot create folders in {ancestor} ({exc.strerror}); give a "
                                "writable folder") from None
    if target.exists() or target.is_symlink():
        if not target.is_dir():
            raise OutputFolderError(f"{label} exists and is not a folder; choose another path")
        if not overwrite:
            raise OutputFolderError(f"{label} already exists; choose another folder or add {flag} "
                                    f"(which takes only a {kind.label} folder written by stewart)")
        ok, why = is_stewart_folder(target, kind)
        if not ok:
            raise OutputFolderError(f"{label} {why}, so it is not a {kind.label} folder of stewart and {flag} "
                                    "will not take it; choose another folder")
    return target


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def _is_any_stewart_folder(path: Path) -> bool:
    return any(is_stewart_folder(path, kind)[0] for kind in KINDS)


def clean_stale(parent: Path, name: str | None = None) -> None:
    """Remove the temporary siblings (`.NAME.partial-PID-*`, `.NAME.old-PID-*`, `.NAME.stream-PID-*`
    of stewart.output.npz_stream) in `parent` left by
    killed commands (their PID no longer runs), of every NAME (or only of `name`); restore a folder
    that a killed swap had moved aside when its NAME is missing."""
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return
    now = _dt.datetime.now().timestamp()
    for entry in entries:
        m = _TEMP_RE.match(entry.name)
        legacy = None if m else _LEGACY_TEMP_RE.match(entry.name)
        match = m or legacy
        if not match or (name is not None and match.group("name") != name):
            continue
        try:
            if entry.is_symlink() or not entry.is_dir(follow_symlinks=False):
                stale = True
            elif m:
                stale = not _pid_alive(int(m.group("pid")))
            else:
                stale = now - entry.stat(follow_symlinks=False).st_mtime > _LEGACY_AGE_S
        except OSError:
            continue
        if not stale:
            continue
        path = Path(entry.path)
        target = parent / match.group("name")
        try:
            if match.group("kind") == "old" and not target.exists() and not target.is_symlink() \
                    and _is_any_stewart_folder(path):
                os.rename(path, target)  # a swap killed between its two renames: undo it
            elif entry.is_symlink() or not path.is_dir():
                path.unlink()
            else:
                shutil.rmtree(path)
        except OSError:
            pass


def temp_name(name: str, kind: str) -> str:
    """A temporary sibling's name for folder NAME (`.NAME.KIND-PID-HEX`; KIND partial, old or
    stream), which clean_stale removes once PID has ended."""
    return f".{name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def write_atomically(out: str | os.PathLike, write: Callable[[Path], None], *, overwrite: bool,
                     kind: FolderKind = REPORT) -> Path:
    """Let `write(tmp)` fill a temporary sibling folder and rename it to `out`; returns the path.

    An existing `out` is replaced only with overwrite=True and only when it is a folder of `kind`
    written by stewart (checked again at the swap); else OutputFolderError and nothing is changed."""
    target = _target(Path(out))
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    clean_stale(parent)
    tmp = parent / temp_name(target.name, "partial")
    old = None
    try:
        tmp.mkdir()
        write(tmp)
        if target.exists() or target.is_symlink():
            if not overwrite:
                raise OutputFolderError(f"{target} appeared while the command was working; it was not replaced")
            ok, why = is_stewart_folder(target, kind)
            if not ok:
                raise OutputFolderError(f"{target} {why}, so it is not a {kind.label} folder of stewart and was "
                                        "not replaced")
            old = parent / temp_name(target.name, "old")
            os.rename(target, old)
            try:
                os.rename(tmp, target)
            except BaseException:
                os.rename(old, target)
                old = None
                raise
        else:
            os.rename(tmp, target)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return target


def fallback_dir(out: str | os.PathLike, *, temp: bool = False) -> Path:
    """A new folder for a command's data when `out` cannot be written: a sibling `NAME-recovered-STAMP`
    when the parent takes new folders (and not `temp`), else one under the system's temporary folder."""
    out = Path(os.path.abspath(out))
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    name = f"{out.name[:100]}-recovered-{stamp}-{uuid.uuid4().hex[:4]}"
    parent = out.parent
    try:
        if parent.is_dir() and not temp:
            probe = tempfile.mkdtemp(prefix=".stewart-probe-", dir=parent)
            os.rmdir(probe)
            return parent / name
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / name


def _reason(exc: BaseException) -> str:
    return " ".join(str(getattr(exc, "strerror", None) or exc).split())[:200]


def with_fallback(out: str | os.PathLike, attempt: Callable[[Path, bool], Path]) -> tuple[Path, str | None]:
    """`attempt(out, False)`, the command's write into its folder; when it fails (OSError,
    OutputFolderError), `attempt(folder, True)` into a fallback folder: a sibling of `out`, else
    one under the system's temporary folder. Returns (the folder written, None or the reason `out`
    could not be written); raises the last error when no folder could be written."""
    try:
        return attempt(Path(out), False), None
    except (OSError, OutputFolderError) as exc:
        reason, last = _reason(exc), exc
    for temp in (False, True):
        folder = fallback_dir(out, temp=temp)
        try:
            return attempt(folder, True), reason
        except (OSError, OutputFolderError) as exc:
            last = exc
            shutil.rmtree(folder, ignore_errors=True)  # a new folder: nothing of it may stay half written
    raise last


class WorkFolder:
    """An output folder filled while the command works (`with WorkFolder(out) as folder:`): created
    on entry with its missing parents; when the body raises (an error, Ctrl-C) before
    `folder.keep()` was called, what was created is removed again, so a command that never got to
    keep a result leaves nothing behind. A folder that existed before is never removed."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.kept = False
        self._created: list[Path] = []

    def __enter__(self) -> WorkFolder:
        missing = []
        p = Path(os.path.abspath(self.path))
        while not p.exists() and not p.is_symlink() and p != p.parent:
            missing.append(p)
            p = p.parent
        clean_stale(p)
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.path}: cannot create the folder ({exc.strerror}); give a "
                                    "writable folder") from None
        self._created = missing  # deepest first
        return self

    def keep(self) -> None:
        """From now on the folder holds a result: it stays whatever happens."""
        self.kept = True

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and not self.kept and self._created:
            shutil.rmtree(self._created[0], ignore_errors=True)
            for parent in self._created[1:]:
                try:
                    parent.rmdir()
                except OSError:
                    break
        return False
