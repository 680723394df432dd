"""Which loop a run takes while numba's cache does not hold its compiled loop yet.

Compiling a controller's segment of the compiled loop (stewart.sim.fast_loop) costs several
seconds of CPU the first time on a machine (BENCHMARKS.md, "What a user waits for"); the readable
reference loop (stewart.sim.loop) computes the same series (tests/test_fast_loop.py) and needs
only the pieces it calls (hydraulics kernel, recorder row, the controller's own compute), which
cost less than half of that to compile. So `simulate(loop="auto")` runs the reference loop while
the segment is neither compiled in this process nor in numba's on-disk cache, as long as the
reference loop's extra cost stays below the compilation's: a rent-or-buy rule on the physics
steps the reference loop has run for that segment in this process, this run's included. Past
`budget_steps()` physics steps it compiles (and loads from the cache from then on); a long first
run compiles at once. Another process (`stewart warmup`, the background warm-up) filling the
cache makes the next run compiled.

Break-even (2-core VM, numba 0.68, BENCHMARKS.md): the segment of a built-in controller costs
~4-7 s of CPU to compile after the shared pieces are cached; the reference loop costs ~1.3-1.7x a
bare mj_step more per physics step than the compiled loop for pid, smc, pff and afsmc (~20 us on
an idle machine), ~3.5x for cascade and ~9x for ARC (their compute is numpy). The default budget,
100k physics steps (50 s simulated at 0.5 ms), loses at most ~2 s against compiling at once for the
first four, ~5 s for cascade and ~12 s for ARC (a run just under the budget); any run saves the
compilation otherwise. `STEWART_COLD_BUDGET_STEPS` sets it (0: compile at once, the behaviour
before this rule).

The pieces every reference-loop run compiles first (the recorder row and the legs' kernel of its
plant, ~3 s of CPU together) compile in parallel: a simulating command on a cold cache (the
console script, stewart.cli) starts `start_helper(plant_kind(file))` (one process, `python -m
stewart.sim.cold_start PLANT`, which compiles them into numba's cache and adds PLANT to a marker;
the plant, one of PLANTS, from a peek at the file's tables) once its scenario file is found,
before reading it loads the simulation (a bad file ends the helper with the command),
compiles the plan's kernels and the controller's own meanwhile (`precompile_compute`), and waits
for it before the first row (`await_helper`); the console script ends it with the command
(`stop_helper`). Not on a single core; STEWART_NO_WARMUP=1 turns it off. The recorder row goes to
whichever of the two gets to it first (`claim_recorder`, a file created once): the helper after
the hydraulics, the run after its own kernels; both compiling it cost the run ~1.3 s.
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import time

from stewart.core.numba_ready import is_ready

__all__ = ["DEFAULT_BUDGET_STEPS", "PIECES_MARKER", "PLANTS", "await_helper", "budget_steps", "choose_compiled",
           "claim_recorder", "compile_pieces", "is_ready", "mark_pieces", "pieces_ready", "plant_kind",
           "precompile_compute", "reference_steps", "start_helper", "stop_helper"]

DEFAULT_BUDGET_STEPS = 100_000  # physics steps (50 s simulated at 0.5 ms; see above)

_SPENT: dict[int, int] = {}  # id of a segment dispatcher -> reference-loop physics steps run for it
PIECES_MARKER = "pieces.json"  # in compile_cache.cache_dir(), beside the warm-up's
_HELPER: list = []  # the helper process this process started, while it may run
HELPER_TIMEOUT_S = 120.0  # the longest wait for the helper (it compiles ~4 s of CPU)


def budget_steps() -> int:
    """Physics steps the reference loop may run per segment while it is not compiled (>= 0)."""
    raw = os.environ.get("STEWART_COLD_BUDGET_STEPS", "")
    try:
        return max(0, int(raw)) if raw.strip() else DEFAULT_BUDGET_STEPS
    except ValueError:
        return DEFAULT_BUDGET_STEPS


def choose_compiled(segment, args, r, *, forced: bool = False) -> bool:
    """Whether run `r` (a run_setup._Run) takes the compiled `segment` (called with `args`): yes when it
    is ready, when `forced` (loop="fast") or when the reference loop's budget for it is spent
    with this run's physics steps; otherwise counts them for it and returns False. A helper of
    this process compiling the shared pieces is waited for first (meanwhile, on the reference
    path, the controller's own kernels compile here)."""
    if is_ready(segment, args):
        return True
    spent = _SPENT.get(id(segment), 0) + int(r.n_rows) * int(r.substeps)
    compiled = forced or spent > budget_steps()
    if not compiled:
        _SPENT[id(segment)] = spent
        precompile_compute(r)
    await_helper()
    return compiled


def reference_steps() -> int:
    """Physics steps run by the reference loop in this process because a segment was cold."""
    return sum(_SPENT.values())


# The legs' kernel a first run's reference loop calls, by plant: without valve and oil options
# (hydraulic_kernel._advance_kernel_plain), with them (the full kernel), with hoses (hose_kernel).
PLANTS = ("plain", "options", "hose")


def plant_kind(path) -> str:
    """Which of PLANTS the scenario file at `path` runs, from a peek at its tables (tomllib only;
    the run reads and checks the file itself): "hose" with a [hose] table, "options" with [valve]
    or [oil], "plain" otherwise and for a file that does not parse. An [oil] of constant modulus
    runs the plain kernel: the helper's guess then costs the run that kernel's compilation."""
    try:
        import tomllib

        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except (OSError, ValueError):
        return "plain"
    if "hose" in doc:
        return "hose"
    return "options" if ("valve" in doc or "oil" in doc) else "plain"


def _legs_of(plant: str):
    """Six legs of the default hydraulics whose per-step call is the kernel `plant` needs."""
    from stewart.physics.hydraulic_params import HydraulicParams
    from stewart.physics.hydraulics import HydraulicLegs

    params = HydraulicParams()
    if plant == "hose":
        from stewart.physics.hose import HoseParams
        from stewart.physics.hose_legs import HoseLegs

        return HoseLegs(params, 6, dt=5e-4, hose=HoseParams())
    if plant == "options":
        from stewart.physics.valve import ValveParams

        return HydraulicLegs(params, 6, dt=5e-4, valve=ValveParams())
    return HydraulicLegs(params, 6, dt=5e-4)


def compile_pieces(*, helper: bool = False, plant: str = "plain") -> None:
    """Compile (or load) the kernels every reference-loop run calls, with the argument types the
    loop passes (read-only slide indices as Platform's, float64 C arrays): the legs' kernel of
    `plant` (one of PLANTS), then the recorder row (stewart.sim.recorder); helper: as the helper
    process, the recorder only unless the run that started it has claimed it."""
    import numpy as np

    legs = _legs_of(plant)
    qpos, index = np.zeros(12), _slide_index()
    legs.advance_from_joints(qpos, qpos.copy(), index, index, np.zeros(6), np.zeros(6))
    if not helper or claim_recorder(os.getpid()):
        compile_recorder(legs)


def pieces_ready(plant: str) -> bool:
    """Whether the pieces marker says the kernels of `plant` are in numba's cache (these sources)."""
    from stewart.sim.compile_cache import cache_key, read_marker

    data = read_marker(PIECES_MARKER)
    return data.get("key") == cache_key() and plant in data.get("plants", ())


def mark_pieces(plants) -> None:
    """Add `plants` to the pieces marker (the marker of other sources or versions is replaced)."""
    from stewart.sim.compile_cache import cache_key, read_marker, write_marker

    key = cache_key()
    data = read_marker(PIECES_MARKER)
    known = set(data.get("plants", ())) if data.get("key") == key else set()
    write_marker(PIECES_MARKER, {"key": key, "plants": sorted(known | set(plants))})


def _claim_path(helper_pid: int):
    from stewart.sim.compile_cache import cache_dir

    return cache_dir() / f"recorder-claim-{helper_pid}"


def claim_recorder(helper_pid: int) -> bool:
    """Whether the caller compiles the recorder row: the first of the helper (pid helper_pid) and
    the run that started it to ask gets True, the other False. A file system that refuses the
    claim's file answers True (both may then compile it, as before the claim)."""
    try:
        os.close(os.open(_claim_path(helper_pid), os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        return True
    except FileExistsError:
        return False
    except OSError:
        return True


def _release_claim(helper_pid: int) -> None:
    try:
        _claim_path(helper_pid).unlink(missing_ok=True)
    except OSError:
        pass


def _slide_index():
    import numpy as np

    index = np.arange(6, dtype=np.int64)
    index.setflags(write=False)  # as Platform.slide_qpos_adr / slide_dof_adr
    return index


def compile_recorder(legs) -> None:
    """Compile (or load) the recorder row and the sensor row as the loop calls them, on a scratch
    recorder (a model with sensors: the sensor row is compiled too)."""
    import types

    import numpy as np

    from stewart.sim.recorder import Recorder

    n_q = 12  # sizes do not enter the compiled signatures
    data = types.SimpleNamespace(qpos=np.zeros(n_q), qvel=np.zeros(n_q), efc_pos=np.zeros(18),
                                 sensordata=np.zeros(3))
    index = _slide_index()
    recorder = Recorder(1, 6, n_q, n_q, n_sensordata=3)
    recorder.record(0, data, 6, legs.state, np.zeros(6), index, index, 0.5, 0, legs)
    recorder.record_sensors(0, data)


def start_helper(plant: str = "plain") -> bool:
    """Start the helper compiling the shared pieces for `plant` (one of PLANTS; plant_kind of the
    scenario file) unless the marker has them, this process may use only one core or
    STEWART_NO_WARMUP=1; True when started."""
    if os.environ.get("STEWART_NO_WARMUP", "") not in ("", "0") or _HELPER or _cores() < 2:
        return False  # asked not to, already started, or no second core to compile on
    try:
        if pieces_ready(plant):
            return False
        _HELPER.append(subprocess.Popen([sys.executable, "-m", "stewart.sim.cold_start", plant],
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL, close_fds=True))
        return True
    except OSError:  # no process to spare: the run compiles them itself
        return False


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def await_helper(timeout_s: float = HELPER_TIMEOUT_S) -> None:
    """Wait until the helper started by this process is done (at most timeout_s [s])."""
    if not _HELPER:
        return
    proc = _HELPER[0]
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    if proc.poll() is not None:
        _HELPER.clear()
        _release_claim(proc.pid)


def stop_helper() -> None:
    """End the helper if it still runs (the command ended before it needed it)."""
    while _HELPER:
        proc = _HELPER.pop()
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        _release_claim(proc.pid)


def precompile_compute(r) -> None:
    """While the helper compiles: compile what a built-in controller's `compute` calls (e.g.
    AFSMC's compiled step) by one update of a copy of it with the first row's argument types (the
    run's own controller is untouched; anything that fails is left to the loop), then the recorder
    row unless the helper has finished or claimed it (`claim_recorder`)."""
    controller = r.controller
    if not _HELPER:
        return
    try:
        if not type(controller).__module__.startswith("controllers."):
            raise TypeError("not a built-in controller: its compute may do more than compute")
        twin = copy.deepcopy(controller)
        refs, extra = r.refs, {}
        x = refs.length[0].copy()
        if getattr(twin, "uses_pressures", False):
            extra["p1"], extra["p2"] = r.legs.state[:, 0].copy(), r.legs.state[:, 1].copy()
        if getattr(twin, "uses_reference_forces", False) and refs.force is not None:
            extra["f_ref"] = refs.force[0]
        twin.compute(r.t[0], refs.length[0], refs.rate[0], refs.acceleration[0], x, x * 0.0, **extra)
    except Exception:  # a compile hint only
        pass
    if _HELPER and _HELPER[0].poll() is None and claim_recorder(_HELPER[0].pid):
        # The helper compiles the hydraulics first: the recorder here, unless it got to it first.
        compile_recorder(r.legs)


def _main(argv) -> int:
    plant = argv[0] if argv and argv[0] in PLANTS else "plain"
    compile_pieces(helper=True, plant=plant)
    mark_pieces([plant])
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))
