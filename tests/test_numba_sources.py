"""numba's cache against the sources (stewart.sim.numba_sources): a cached caller whose callee in
another file changed gives the callee's new result once the check has run, and a file only touched
(same text) keeps the cache."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from stewart.sim import numba_sources

_CALLER = """
from numba import njit
from pkg.callee import step

@njit(cache=True)
def run(x):
    return 10.0 * step(x)
"""
_CALLEE = """
from numba import njit

@njit(cache=True)
def step(x):
    return x + {increment}
"""


def _write_callee(pkg, increment: str, stamp_s: float) -> None:
    path = pkg / "callee.py"
    path.write_text(_CALLEE.format(increment=increment))
    os.utime(path, (stamp_s, stamp_s))  # a new time stamp even on a coarse file system


def _run(tmp_path, check: bool) -> tuple[str, float, int]:
    """One process: the check (or not), then the cached caller; what the check found, the result
    and the caller's cache hits (1: loaded from numba's cache, 0: compiled)."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from stewart.sim.numba_sources import ensure_fresh
        found = ensure_fresh([{str(tmp_path / "pkg")!r}], {str(tmp_path / "marker.json")!r}) if {check} else "-"
        from pkg.caller import run
        print(found.replace(" ", "_"), run(1.0), sum(run.stats.cache_hits.values()))
    """)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # numba's in-tree cache
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    found, result, hits = out.stdout.split()
    return found.replace("_", " "), float(result), int(hits)


def test_a_changed_callee_in_another_file_reaches_the_cached_caller(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(_CALLER)
    _write_callee(pkg, "1.0", 1_000_000_000)
    assert _run(tmp_path, check=True) == ("cleared", 20.0, 0)  # no marker yet: nothing trusted

    _write_callee(pkg, "2.0", 1_000_000_100)  # the callee's text changes, the caller's file does not
    # numba alone keeps the caller's stale code (its documented limitation, the reason for the check;
    # should numba ever track callees, this line fails and the check may go)
    assert _run(tmp_path, check=False) == ("-", 20.0, 1)
    assert _run(tmp_path, check=True) == ("cleared", 30.0, 0)  # compiled against the new callee

    _write_callee(pkg, "2.0", 1_000_000_200)  # touched (a checkout, a reinstall): same text
    assert _run(tmp_path, check=True) == ("same text", 30.0, 1)  # the cache is kept


def test_the_package_check_covers_the_kernels_and_is_current_after_import():
    import stewart

    sources = {p.relative_to(numba_sources._HERE).as_posix() for p in numba_sources.kernel_sources()}
    for module in ("stewart/physics/hydraulic_kernel.py", "stewart/physics/hose_kernel.py",
                   "stewart/sim/recorder.py", "controllers/afsmc_kernel.py", "stewart/sim/_fast_segment.py",
                   "stewart/physics/hydraulics.py"):  # the recorder's kernel freezes its constants
        assert module in sources, module
    # every module that imports numba (a kernel's home), now and after any new one is added
    import re

    uses_numba = re.compile(rb"^\s*(from|import) numba\b", re.M)
    for path in numba_sources._sources([numba_sources._HERE / "stewart", numba_sources._HERE / "controllers"]):
        if uses_numba.search(path.read_bytes()):
            assert path.relative_to(numba_sources._HERE).as_posix() in sources, f"{path}: add its package to _ROOTS"
    assert not any(m.startswith(("stewart/cli/", "stewart/scenario/")) for m in sources)  # edits there keep it
    assert not any("__pycache__" in m for m in sources)  # generated segments carry their own digest
    assert stewart.__version__ and numba_sources.ensure_fresh() == "unchanged"  # `import stewart` ran it


_LEGS = """
import numpy as np
from stewart.physics.hose import HoseParams
from stewart.physics.hose_kernel import _advance_hose_from_joints
from stewart.physics.hose_legs import HoseLegs
from stewart.physics.hydraulic_params import HydraulicParams
import stewart
legs = HoseLegs(HydraulicParams(), 6, dt=5e-4, hose=HoseParams())
qpos, qvel, index = np.zeros(12), np.zeros(12), np.arange(6)
qvel[:6] = 0.05  # the rods move
u, force = np.full(6, 0.2), np.zeros(6)
for _ in range(20):
    legs.advance_from_joints(qpos, qvel, index, index, u, force)
hits = sum(_advance_hose_from_joints.stats.cache_hits.values())
print(stewart._NUMBA_CACHE.replace(" ", "_"), repr(float(force.sum())), hits)
"""


@pytest.mark.slow
def test_an_edited_kernel_module_of_the_package_reaches_its_cached_callers(tmp_path):
    # The case seen: the hose kernel (hose_kernel.py) calls hydraulic_kernel.py's compiled valve
    # flow `_sq`; after an edit of hydraulic_kernel.py numba alone loaded the old hose kernel
    # (checked by hand with the check turned off: the same force, a cache hit). A copy of the package.
    import shutil

    for root in ("stewart", "controllers"):
        shutil.copytree(numba_sources._HERE / root, tmp_path / root, ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(tmp_path)

    def run(**extra):
        out = subprocess.run([sys.executable, "-c", _LEGS], env={**env, **extra}, cwd=tmp_path,
                             capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[-2000:]
        found, total, hits = out.stdout.split()[-3:]
        return found, float(total), int(hits)

    found, before, hits = run()
    assert (found, hits) == ("cleared", 0)  # no marker yet
    assert run() == ("unchanged", before, 1)  # loaded from the copy's cache
    kernel = tmp_path / "stewart" / "physics" / "hydraulic_kernel.py"
    text, old = kernel.read_text(), "    return d / math.sqrt(math.sqrt(d * d + pcr2))\n"
    assert text.count(old) == 1
    kernel.write_text(text.replace(old, "    return 0.5 * d / math.sqrt(math.sqrt(d * d + pcr2))\n"))  # half the flow
    found, after, hits = run()
    assert (found, hits) == ("cleared", 0) and after != before  # the cached hose kernel dropped, compiled anew ...
    fresh = tmp_path / "empty_cache"
    assert run(NUMBA_CACHE_DIR=str(fresh)) == ("cleared", after, 0)  # ... as an empty cache compiles it, bit for bit


def test_the_clear_of_a_fresh_cache_does_not_import_numba(tmp_path, monkeypatch):
    """A first import on an empty cache folder (a fresh install) has nothing to delete: the check
    answers "cleared" without importing numba (~0.45 s before the first run's helper starts); a
    cache file of a kernel module there is seen, so the check goes on to numba's locators."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = "import sys, stewart; print(stewart._NUMBA_CACHE, 'numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["cleared", "False"]
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    modules = numba_sources.kernel_sources()
    assert not numba_sources._may_hold_cache(modules)  # the marker alone is not a cache file
    stale = tmp_path / "numba" / "some" / "folder" / f"{modules[0].stem}.kernel-12.py311.nbi"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"")
    assert numba_sources._may_hold_cache(modules)
    other = tmp_path / "numba" / "unrelated_module.kernel-3.py311.nbi"  # not one of ours: kept
    other.write_bytes(b"")
    stale.unlink()
    assert not numba_sources._may_hold_cache(modules)
