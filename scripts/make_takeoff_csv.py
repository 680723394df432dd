"""Write scenarios/data/takeoff_737.csv: a Boeing 737 take-off from JSBSim, as the vehicle motion of
the bundled `takeoff_classical` / `takeoff_mpc` scenarios (docs/cueing.md "Vehicle models").

    pip install jsbsim==1.3.3        # its wheel ships the aircraft (aircraft/737) and scripts
    .venv/bin/python scripts/make_takeoff_csv.py [--out scenarios/data/takeoff_737.csv]

JSBSim runs the 737 from `reset00` (on the runway, at rest), engines running; the CSV starts
after SETTLE_S of brakes held at idle (the gear settling), then: idle to t = 1 s, full throttle from 1 s, brakes released at 3 s; at 140 kt a pitch-
attitude loop on the elevator (PD, target raised at 2.5 deg/s to 10 deg) rotates it, and the
run ends LIFTOFF_TAIL_S after the main gear leaves the ground. The CSV holds JSBSim's pilot-point
specific force (accelerations/a-pilot-{x,y,z}-ft_sec2: body axes x forward, y right, z down,
gravity excluded) and body rates (velocities/{p,q,r}-rad_sec), converted to the vehicle frame of
stewart.cueing (x forward, y left, z up: y and z change sign; ft -> m), sampled at 100 Hz. JSBSim
is deterministic, so the file is reproduced bit for bit by the same JSBSim version; the simulator
itself does not need JSBSim (the scenario reads the CSV).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

FT_M = 0.3048
STEP_HZ = 600  # JSBSim step [Hz]
OUT_EVERY = 6  # 600 Hz -> 100 Hz in the CSV
ROTATE_KT = 140.0
PITCH_TARGET_DEG = 10.0
PITCH_RATE_DEG_S = 2.5
LIFTOFF_TAIL_S = 8.0
SETTLE_S = 6.0  # the gear settles after the initial condition; the CSV starts after this


def run(dt_s: float = 1.0 / STEP_HZ):
    import jsbsim

    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("737")
    fdm.load_ic("reset00", True)
    fdm.set_dt(dt_s)
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    rows = []
    target = None
    liftoff = None
    while True:
        t = fdm.get_sim_time() - SETTLE_S
        fdm["fcs/throttle-cmd-norm[0]"] = fdm["fcs/throttle-cmd-norm[1]"] = 0.0 if t < 1.0 else 1.0
        brake = 1.0 if t < 3.0 else 0.0
        fdm["fcs/left-brake-cmd-norm"] = fdm["fcs/right-brake-cmd-norm"] = brake
        if target is None and fdm["velocities/vc-kts"] >= ROTATE_KT:
            target = fdm["attitude/theta-deg"]
        if target is not None:
            target = min(PITCH_TARGET_DEG, target + PITCH_RATE_DEG_S * dt_s)
            err = target - fdm["attitude/theta-deg"]
            elev = -(0.15 * err - 2.0 * fdm["velocities/q-rad_sec"])
            fdm["fcs/elevator-cmd-norm"] = float(np.clip(elev, -1.0, 1.0))
        if liftoff is None and target is not None and fdm["position/h-agl-ft"] > 12.0:
            liftoff = t
        if t >= -1e-9:
            rows.append([max(t, 0.0),
                         FT_M * fdm["accelerations/a-pilot-x-ft_sec2"],
                         -FT_M * fdm["accelerations/a-pilot-y-ft_sec2"],
                         -FT_M * fdm["accelerations/a-pilot-z-ft_sec2"],
                         fdm["velocities/p-rad_sec"], -fdm["velocities/q-rad_sec"], -fdm["velocities/r-rad_sec"]])
        if liftoff is not None and t > liftoff + LIFTOFF_TAIL_S:
            break
        if t > 120.0:
            raise RuntimeError("no lift-off within 120 s")
        fdm.run()
    return np.array(rows), liftoff


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "scenarios/data/takeoff_737.csv"))
    args = ap.parse_args()
    a, liftoff = run()
    a = a[::OUT_EVERY]
    a[:, 0] = np.round(a[:, 0], 6)
    with open(args.out, "w") as fh:
        fh.write("t_s,f_x,f_y,f_z,omega_x,omega_y,omega_z\n")
        for row in a:
            fh.write(",".join(f"{v:.6g}" for v in row) + "\n")
    print(f"{args.out}: {len(a)} rows, {a[-1, 0]:.2f} s, lift-off at {liftoff:.2f} s, "
          f"peak f_x {a[:, 1].max():.3f} m/s^2")


if __name__ == "__main__":
    main()
