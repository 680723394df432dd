"""Filling numba's on-disk cache with the compiled loops, so that a run does not wait for numba.

A run's compiled loop (stewart.sim.fast_loop) is one numba function per controller kernel that
links the hydraulics, the recorder, the supply model and the kernel into it (numba loads those
callees from its cache but generates code for them again inside every new loop), so each
controller's loop costs several seconds of CPU to compile once per machine (BENCHMARKS.md, "What a
user waits for"). Until it is in the cache, runs take the reference loop (stewart.sim.cold_start:
the same series). `warm()` compiles the loop of every built-in controller that has a compiled
step, and the kernels of `prepare`, by running a two-row plan of the bundled heave_sine scenario
with loop="fast", in parallel processes (one per core, at most 3), then the kernels of prepare's
limit checks (which a short run takes only from the cache).

Two ways it runs:
- `stewart warmup` (in the foreground, with one line per controller; for install scripts and CI);
- in the background after a simulating command (run, compare, sweep, tune, freqresp) on a cold
  cache, when stdout and stderr are both a terminal or STEWART_WARMUP=1 asks for it (the console
  script starts `python -m stewart.scenario.warmup` at low priority, detached, and says so on
  stderr); never for docs, scenarios, sweeps, render, --help or --version, nor in pipes, scripts and
  CI logs; `STEWART_NO_WARMUP=1` turns it off. A marker beside numba's cache records the sources
  and versions it was compiled for (`cache_key`); a lock file keeps a second warm-up from starting.
  It writes only numba's cache and its two files there (docs/safety.md).

This module imports nothing heavy at import time: the console script checks the marker cheaply.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from stewart.sim.compile_cache import cache_key

__all__ = ["cache_key", "is_warm", "start_in_background", "warm"]

_MARKER = "warm.json"
_LOCK = "warm.lock"


def _cache_dir() -> Path:
    from stewart.sim.compile_cache import cache_dir

    return cache_dir()


def is_warm(key: str | None = None) -> bool:
    """Whether the marker of a finished warm-up for these sources and versions is there."""
    try:
        data = json.loads((_cache_dir() / _MARKER).read_text())
    except (OSError, ValueError):
        return False
    return data.get("key") == (cache_key() if key is None else key)


def _controllers() -> list[str]:
    from controllers.registry import CONTROLLER_NAMES

    return [n for n in CONTROLLER_NAMES if n != "afsmc_paper"]  # afsmc_paper runs the Python loop


def _warm_one(name: str) -> tuple[str, float, str]:
    """Compile the loop of controller `name` (a two-row run of heave_sine); (name, seconds, note)."""
    start = time.perf_counter()
    from stewart.assets import scenarios_dir
    from stewart.scenario.plan import prepare
    from stewart.scenario.runner import run_prepared
    from stewart.scenario.schema import load_scenario

    scenario = load_scenario(scenarios_dir() / "heave_sine.toml")
    scenario = scenario.with_overrides(duration_s=2.5 * (scenario.physics_dt_s or 5e-4))
    plan = prepare(scenario, [name])
    outcome = run_prepared(plan, [name], loop="fast")  # "auto" would not compile a cold loop
    note = "ok" if outcome.runs and outcome.runs[0].result.status == "ok" else f"run {outcome.error}"
    return name, time.perf_counter() - start, note


def _compile_checks() -> None:
    """Compile prepare's joint-angle and leg-clearance kernels into numba's cache: a run takes their
    numpy twins until they are there (stewart.physics.mechanical_limits.COLD_NUMPY_SAMPLES), so the
    two-row runs of `_warm_one` do not compile them."""
    from stewart.physics.mechanical_limits import JointGeometry, angles_and_distances
    from stewart.physics.platform_model import load_platform

    platform = load_platform()
    angles_and_distances(JointGeometry.from_platform(platform), platform.home_position[None],
                         platform.home_quaternion[None], compiled=True)


def _workers(n_jobs: int) -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return max(1, min(3, cores, n_jobs))


def warm(controllers=None, *, progress=None) -> list[tuple[str, float, str]]:
    """Compile the loops of `controllers` (default: every built-in one with a compiled step) into
    numba's cache and write the marker; [(name, seconds, "ok" or why not)]. progress(line) gets
    one line per controller."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    key = cache_key()
    names = list(controllers) if controllers is not None else _controllers()
    try:
        ctx = multiprocessing.get_context("fork")
    except ValueError:
        ctx = None
    done = []
    if ctx is None or _workers(len(names)) == 1:
        for name in names:
            done.append(_warm_one(name))
            if progress is not None:
                progress(f"{done[-1][0]:<10} {done[-1][1]:6.1f} s  {done[-1][2]}")
    else:
        with ProcessPoolExecutor(_workers(len(names)), mp_context=ctx) as pool:
            for fut in as_completed([pool.submit(_warm_one, n) for n in names]):
                done.append(fut.result())
                if progress is not None:
                    progress(f"{done[-1][0]:<10} {done[-1][1]:6.1f} s  {done[-1][2]}")
    _compile_checks()
    if controllers is None and all(note == "ok" for _, _, note in done):
        from stewart.sim import cold_start

        for plant in cold_start.PLANTS:  # mostly loaded from the cache the loops filled: no helper needed
            cold_start.compile_pieces(plant=plant)
        cold_start.mark_pieces(cold_start.PLANTS)
        path = _cache_dir() / _MARKER
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps({"key": key, "controllers": names}) + "\n")
        os.replace(tmp, path)
    return done


def _lock_is_live(lock: Path) -> bool:
    try:
        pid = int(lock.read_text().strip() or 0)
        os.kill(pid, 0)
        return True
    except (OSError, ValueError):
        return False


def start_in_background() -> bool:
    """Start the warm-up detached at low priority unless the cache is warm, one is running or
    STEWART_NO_WARMUP=1; True when it was started (the caller says so)."""
    if os.environ.get("STEWART_NO_WARMUP", "") not in ("", "0"):
        return False
    try:
        if is_warm():
            return False
        lock = _cache_dir() / _LOCK
        if lock.exists() and _lock_is_live(lock):
            return False
        subprocess.Popen([sys.executable, "-m", "stewart.scenario.warmup", "--background"],
                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, close_fds=True)
        return True
    except OSError:  # a read-only install or no fork: the runs compile for themselves
        return False


def _background() -> int:
    lock = _cache_dir() / _LOCK
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        if _lock_is_live(lock):
            return 0
        lock.unlink(missing_ok=True)
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    try:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        if hasattr(os, "nice"):
            os.nice(10)
        os.environ["STEWART_NO_WARMUP"] = "1"
        warm()
    finally:
        lock.unlink(missing_ok=True)
    return 0


if __name__ == "__main__" and "--background" in sys.argv:
    raise SystemExit(_background())
