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
bare mj_step more per physics step than the compiled loop (pid, smc, pff, afsmc; ~3.5x cascade,
~9x ARC), ~20 us on an idle machine: 4-7 s / 20 us = 200k-350k steps. `STEWART_COLD_BUDGET_STEPS`
sets the budget (0: compile at once, the behaviour before this rule).
"""

from __future__ import annotations

import os

__all__ = ["DEFAULT_BUDGET_STEPS", "budget_steps", "compile_pays", "is_ready", "reference_steps"]

DEFAULT_BUDGET_STEPS = 200_000  # physics steps (100 s simulated at 0.5 ms), the low end above

_SPENT: dict[int, int] = {}  # id of a segment dispatcher -> reference-loop physics steps run for it


def budget_steps() -> int:
    """Physics steps the reference loop may run per segment while it is not compiled (>= 0)."""
    raw = os.environ.get("STEWART_COLD_BUDGET_STEPS", "")
    try:
        return max(0, int(raw)) if raw.strip() else DEFAULT_BUDGET_STEPS
    except ValueError:
        return DEFAULT_BUDGET_STEPS


def is_ready(dispatcher, args) -> bool:
    """Whether calling the numba `dispatcher` with `args` compiles nothing: compiled in this
    process, or in numba's on-disk cache for this machine (its index holds the signature under
    the key numba itself looks up, numba.core.caching.Cache._index_key). A numba without these
    internals answers True (the caller compiles, as without this check)."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        if sig in dispatcher.overloads:
            return True
        cache = dispatcher._cache
        key = cache._index_key(sig, dispatcher.targetctx.codegen())
        return key in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 (another numba: keep the old behaviour)
        return True


def compile_pays(segment, args, steps: int) -> bool:
    """True when the run of `steps` physics steps should take the compiled `segment` (ready, or
    the reference loop's budget for it spent); otherwise counts the steps and returns False."""
    if is_ready(segment, args):
        return True
    spent = _SPENT.get(id(segment), 0) + int(steps)
    if spent > budget_steps():
        return True
    _SPENT[id(segment)] = spent
    return False


def reference_steps() -> int:
    """Physics steps run by the reference loop in this process because a segment was cold."""
    return sum(_SPENT.values())
