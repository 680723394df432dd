"""Paired first runs of this checkout and another version of the sources, alternated.

    python benchmarks/first_run_pairs.py OTHER_SOURCE [--pairs 6] [--scenario heave_sine]

Each pair: `stewart run SCENARIO --no-figures --duration 1` as the console script runs it, on an
empty numba cache (fresh NUMBA_CACHE_DIR and STEWART_CACHE_DIR), helper included, first with this
checkout's package, then with the one under OTHER_SOURCE (a folder holding stewart/ and
controllers/, e.g. a `git worktree add` of an earlier commit; it runs with PYTHONPATH set to it,
the helper too). Prints each pair's wall times and the median of the paired differences: on a VM
whose speed drifts, alternating pairs compares the versions better than two separate medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
RUN = ("import sys; from stewart.cli import console_main; "
       "sys.exit(console_main(['run', sys.argv[2], '--no-figures', '--duration', '1', '--quiet', "
       "'--out', sys.argv[1]]))")


def first_run(source: Path, scenario: str = "heave_sine") -> float:
    """Wall time [s] of one first run of the package under `source` on an empty cache."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(source), "NUMBA_CACHE_DIR": f"{tmp}/numba",
               "STEWART_CACHE_DIR": f"{tmp}/stewart", "STEWART_NO_WARMUP": "0"}
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", RUN, f"{tmp}/out", scenario], env=env, cwd=tmp,
                              capture_output=True, text=True)
        wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        raise SystemExit(f"the first run of {source} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return wall


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("other", type=Path, help="folder holding the other version's stewart/ and controllers/")
    p.add_argument("--pairs", type=int, default=6)
    p.add_argument("--scenario", default="heave_sine", help="a bundled scenario's name or a file")
    args = p.parse_args()
    other = args.other.resolve()
    if not (other / "stewart" / "__init__.py").is_file():
        raise SystemExit(f"{other} holds no stewart/ package; give a checkout of another version")
    print(f"load average before: {os.getloadavg()}")
    saved = []
    for i in range(args.pairs):
        this, then = first_run(HERE, args.scenario), first_run(other, args.scenario)
        saved.append(then - this)
        print(f"pair {i + 1}: this {this:.2f} s, other {then:.2f} s, saved {then - this:+.2f} s")
    faster = sum(s > 0 for s in saved)
    print(f"this checkout faster in {faster} of {len(saved)} pairs; median saved {statistics.median(saved):+.2f} s; "
          f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
