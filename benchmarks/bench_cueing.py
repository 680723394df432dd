"""Cost of one cueing step: classical washout (compiled) and MPC (OSQP), against a bare mj_step.

    .venv/bin/python benchmarks/bench_cueing.py [--manoeuvre lane_change] [--repeat 3]

Per algorithm: the whole step (the MPC: bounds, the exact corrections, OSQP's update and solve,
the applied-tilt clip) timed around each call of `step` in Python, median / 99th percentile / max
over the manoeuvre, best of --repeat runs of the median; the classical washout's compiled run
divided by its steps, and so the MPC with preview (the whole run over its steps: its p99 and
max are that mean). A bare `mujoco.mj_step` loop of the platform model (0.5 ms step) timed in
the same process gives the ratio; `uptime`'s load average before and after (a shared machine:
the coordinator re-measures on a quiet one).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stewart.cueing import ClassicalWashout, MpcCueing, manoeuvre, platform_limits
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.platform_model import load_platform


def bare_us(platform, n=5000) -> float:
    d = mujoco.MjData(platform.model)
    platform.assemble(d, np.concatenate([platform.home_position, platform.home_quaternion]))
    d.ctrl[:] = platform.static_leg_forces(d)
    start = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(platform.model, d)
    return (time.perf_counter() - start) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--manoeuvre", default="lane_change")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    platform = load_platform()
    limits = platform_limits(platform, HydraulicParams())
    vehicle = manoeuvre(args.manoeuvre)
    bare = bare_us(platform)
    rows = []
    for algo, period in (("classical", 5e-4), ("mpc", 1e-2), ("mpc preview", 1e-2)):
        t = np.arange(0.0, vehicle.duration_s, period)
        f, w = vehicle.at(t)
        meds, p99s, maxs = [], [], []
        for _ in range(args.repeat):
            if algo == "classical":
                a = ClassicalWashout.from_dict({}, period)
                a.run(f[:0], w[:0])  # compiled (or loaded from the cache) outside the timing
                start = time.perf_counter()
                a.run(f, w)
                per = np.array([(time.perf_counter() - start) / t.size])
            elif algo == "mpc preview":  # the future averaged per interval inside `run`: whole run / steps
                a = MpcCueing.from_dict({"reference_preview": 1.0}, period, limits=limits,
                                        reference_point_m=(0.0, 0.0, 1.0))
                start = time.perf_counter()
                a.run(f, w)
                per = np.array([(time.perf_counter() - start) / t.size])
            else:
                a = MpcCueing.from_dict({}, period, limits=limits, reference_point_m=(0.0, 0.0, 1.0))
                per = np.empty(t.size)
                for k in range(t.size):
                    start = time.perf_counter()
                    a.step(f[k], w[k])
                    per[k] = time.perf_counter() - start
            meds.append(np.median(per))
            p99s.append(np.percentile(per, 99))
            maxs.append(per.max())
        best = int(np.argmin(meds))
        rows.append((algo, period, meds[best], p99s[best], maxs[best]))
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}; bare mj_step {bare:.1f} us\n")
    print("| algorithm | cueing period | step median | p99 | max | median / bare mj_step | median / period |")
    print("|---|---|---|---|---|---|---|")
    for algo, period, med, p99, mx in rows:
        print(f"| {algo} | {period * 1e3:g} ms | {med * 1e6:.1f} us | {p99 * 1e6:.1f} us | {mx * 1e6:.0f} us | "
              f"{med * 1e6 / bare:.1f}x | {med / period:.3f} |")


if __name__ == "__main__":
    main()
