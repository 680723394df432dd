"""Keeping numba's on-disk cache of stewart's and controllers' kernels consistent with their sources.

numba's `cache=True` checks only the source of the file that defines a cached function: a cached
caller is not invalidated when a callee in another file changes (numba issues #1833, #9483; its
docs, "Cache invalidation fails to recognize changes in symbols defined in a different file"), so
after an in-place upgrade or an edit of e.g. hydraulic_kernel.py the cached hose kernel kept the
old hydraulics and gave wrong results. `ensure_fresh()` (called by `import stewart`) keeps a
digest of the text of every module a kernel may use in a marker
beside numba's cache (stewart/__pycache__, or NUMBA_CACHE_DIR); when the digest differs, it
deletes numba's cache files of those modules (*.nbi, *.nbc, where numba's own locators put them:
NUMBA_CACHE_DIR, else the in-tree __pycache__, else the user-wide cache), so that every caller compiles
against the sources as they are; the generated segments of the compiled loop
(stewart.sim.fast_loop, named by a digest of the main sources they compile in) likewise.

The modules a kernel may use: the kernels live in stewart.sim, stewart.cueing, stewart.physics
and controllers (tests/test_numba_sources.py checks that every module importing numba is covered),
and the layer contract (pyproject.toml) lets those import only stewart.sim and the layers below it
and controllers; so every .py file of stewart/core, physics, motion, cueing, sim and controllers/
(~95; stewart.assets holds data;
callees and the global constants numba freezes into a kernel alike). An edit of the CLI, the
scenario, output or sweep layers keeps the cache.

Cost on the run path: the marker also keeps every file's size and time stamp; while they are
unchanged (every run after the first) the check is a stat of each file (median 1.2 ms for ~75
files at load 4, 3.8 ms for 96 files at load 6.5, on the shared 2-core VM); otherwise it reads
them (3.5-16 ms) and deletes only when their text changed. Not
covered: another version of the sources running at the same time from the same install (it may
write its old cache again).
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib

__all__ = ["ensure_fresh", "kernel_sources"]

_ROOTS = ("stewart/core", "stewart/physics", "stewart/motion", "stewart/cueing", "stewart/sim", "controllers")
_HERE = pathlib.Path(__file__).resolve().parents[2]  # the folder holding stewart/ and controllers/


def _sources(roots) -> list[pathlib.Path]:
    found = []
    for root in roots:
        for folder, subfolders, files in os.walk(root):
            subfolders[:] = [d for d in subfolders if d != "__pycache__"]  # generated code, caches
            found.extend(pathlib.Path(folder, f) for f in files if f.endswith(".py"))
    return sorted(found)


def _stat_key(paths) -> str:
    h = hashlib.sha256()
    for path in paths:
        st = path.stat()
        h.update(f"{path}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def kernel_sources() -> list[pathlib.Path]:
    """The source files whose text the check digests (the modules a kernel may use)."""
    return _sources(_HERE / r for r in _ROOTS)


def _text_digest(paths) -> str:
    h = hashlib.sha256()
    for path in paths:
        h.update(f"{path}\n".encode() + hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def _marker_path() -> pathlib.Path:
    """Beside numba's cache of these modules: in NUMBA_CACHE_DIR when set, else stewart's own
    __pycache__, else (a read-only install) $XDG_CACHE_HOME (or ~/.cache)/stewart."""
    where = os.environ.get("NUMBA_CACHE_DIR", "")
    if where:
        return pathlib.Path(where) / "stewart_numba_sources.json"
    in_tree = _HERE / "stewart" / "__pycache__"
    if os.access(in_tree, os.W_OK) or (not in_tree.exists() and os.access(in_tree.parent, os.W_OK)):
        return in_tree / "numba_sources.json"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (pathlib.Path(xdg) if xdg else pathlib.Path.home() / ".cache") / "stewart" / "numba_sources.json"


def ensure_fresh(roots=None, marker: pathlib.Path | None = None) -> str:
    """Delete numba's cache of the modules under `roots` (default: those a kernel may use, see
    above) when their text differs from the digest in `marker` (default
    beside numba's cache). Returns what it found: "unchanged" (same stat), "same text"
    (touched, not changed) or "cleared" (also on the first call, when no marker was there: a cache
    from before this check, or from another version, is not trusted)."""
    generated = roots is None  # the package's own check: the compiled loop's segments too
    roots = [_HERE / r for r in _ROOTS] if roots is None else [pathlib.Path(r) for r in roots]
    try:
        marker = _marker_path() if marker is None else pathlib.Path(marker)
        try:
            old = json.loads(marker.read_text())
        except (OSError, ValueError):
            old = {}
        sources = _sources(roots)
        stat_key = _stat_key(sources)
        if old.get("stat") == stat_key:
            return "unchanged"
        digest = _text_digest(sources)
        found = "same text" if old.get("text") == digest else "cleared"
        if found == "cleared":
            _clear(sources + (_segments() if generated else []))
        marker.parent.mkdir(parents=True, exist_ok=True)
        tmp = marker.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps({"stat": stat_key, "text": digest}) + "\n")
        os.replace(tmp, marker)  # a reader never sees half of it
        return found
    except OSError:  # a read-only install without a writable cache folder: numba's own rules
        return "unchecked"


def _segments() -> list[pathlib.Path]:
    from stewart.sim.compile_cache import cache_dir

    return sorted(cache_dir().glob("segment_*.py"))


def _may_hold_cache(modules) -> bool:
    """False when numba certainly holds no cache file of `modules`, told without importing numba
    (~0.45 s, which a first run would pay before its compile helper starts): with NUMBA_CACHE_DIR
    no `<stem>.*.nbi|nbc` under it; otherwise no such file in a module's writable __pycache__ (the
    in-tree place numba chooses first). True whenever it cannot tell (a read-only folder, where
    numba's own locators decide)."""
    stems = {m.stem for m in modules}
    where = os.environ.get("NUMBA_CACHE_DIR", "")
    if where:
        return any(f.name.split(".", 1)[0] in stems for f in pathlib.Path(where).rglob("*.nb[ic]"))
    for folder in {pathlib.Path(m).parent for m in modules}:
        cache = folder / "__pycache__"
        if not os.access(cache if cache.exists() else folder, os.W_OK):
            return True
        if any(f.name.split(".", 1)[0] in stems for f in cache.glob("*.nb[ic]")):
            return True
    return False


def _clear(modules) -> None:
    """Delete numba's index and data files of `modules` in the folder numba's locators choose for
    each (the first that accepts it, as numba does; it names each file
    `<module stem>.<function>-<line>.pyXY.nbi|nbc`)."""
    if not _may_hold_cache(modules):
        return  # nothing to delete (a fresh install or cache folder)
    from numba.core import caching

    def probe():  # a stand-in function for the locators, which read only its first line number
        pass

    for module in modules:
        for cls in caching.CacheImpl._locator_classes:
            locator = cls.from_function(probe, str(module))
            if locator is not None:
                break
        else:
            continue  # numba could not cache it either
        for suffix in ("nbi", "nbc"):
            for path in pathlib.Path(locator.get_cache_path()).glob(f"{module.stem}.*.{suffix}"):
                try:
                    path.unlink()
                except FileNotFoundError:  # another process cleared it meanwhile
                    pass
