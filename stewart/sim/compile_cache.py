"""Where the compiled loops' generated modules and numba's cache of them live (stewart.sim.fast_loop),
the key of what the compiled code depends on (`cache_key`) and the markers beside it (the warm-up's,
stewart.scenario.warmup; the shared pieces', stewart.sim.cold_start). Imports nothing heavy: the
console script asks it whether the cache is warm before any simulation module is loaded."""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import platform
import sys
import tempfile

__all__ = ["cache_dir", "cache_key", "read_marker", "write_marker"]

_ROOTS = ("stewart", "controllers")


def _writable(path: pathlib.Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return True
    except OSError:
        return False


def cache_dir() -> pathlib.Path:
    """Folder of the generated segment modules, where numba keeps its compiled code too:
    $STEWART_CACHE_DIR/fast_loop if set, else the package's own __pycache__/fast_loop (beside
    numba's cache of the other kernels; no user folder is touched), else, for a read-only
    install, $XDG_CACHE_HOME (or ~/.cache)/stewart/fast_loop, else a temporary folder."""
    base = os.environ.get("STEWART_CACHE_DIR")
    candidates = [pathlib.Path(base) / "fast_loop"] if base else []
    candidates.append(pathlib.Path(__file__).resolve().parent / "__pycache__" / "fast_loop")
    xdg = os.environ.get("XDG_CACHE_HOME")
    candidates.append((pathlib.Path(xdg) if xdg else pathlib.Path.home() / ".cache") / "stewart" / "fast_loop")
    for path in candidates:
        if _writable(path):
            return path
    path = pathlib.Path(tempfile.gettempdir()) / f"stewart-fast-loop-{os.getuid()}"
    path.mkdir(parents=True, exist_ok=True)
    return path


def cache_key() -> str:
    """A digest of what the compiled code depends on: every source file's size and time stamp
    (as numba keys its own cache), numba's version, Python's, the machine type and
    NUMBA_CACHE_DIR (another cache folder is another cache)."""
    from importlib.metadata import PackageNotFoundError, version

    h = hashlib.sha256()
    here = pathlib.Path(__file__).resolve().parents[2]
    for root in _ROOTS:
        for path in sorted((here / root).rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            st = path.stat()
            h.update(f"{path.relative_to(here)}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    try:
        numba_version = version("numba")
    except PackageNotFoundError:
        numba_version = "?"
    h.update(f"{numba_version} {sys.version_info[:3]} {platform.machine()} "
             f"{os.environ.get('NUMBA_CACHE_DIR', '')}".encode())
    return h.hexdigest()[:20]


def read_marker(name: str) -> dict:
    """The JSON marker `name` in cache_dir() ({} when absent or unreadable)."""
    try:
        data = json.loads((cache_dir() / name).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def write_marker(name: str, data: dict) -> None:
    """Write the JSON marker `name` in cache_dir() atomically (a reader never sees half of it)."""
    path = cache_dir() / name
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(data) + "\n")
    os.replace(tmp, path)
