"""Where and at what frequency the platform vibrates on a cueing scenario, against the leg's
position in its stroke and the oil column's stiffness there (docs/cueing.md "Cascade near the
stroke ends").

    .venv/bin/python benchmarks/cueing_stroke_vibration.py cueing_braking_mpc cascade

Per 0.25 s window: the felt specific force at the head high-passed at 30 Hz (RMS), the leg whose
force oscillates most, its stroke share (0 retracted, 1 extended), the dominant frequency of its
high-passed force, its column stiffness k_h = beta (A1^2 / V1 + A2^2 / V2) over mid-stroke's and
the largest |spool|. Printed where the vibration exceeds 0.5 m/s^2 and every 2 s.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stewart.physics.hydraulic_params import HydraulicParams  # noqa: E402
from stewart.scenario.runner import prepare, run_prepared  # noqa: E402
from stewart.scenario.schema import load_scenario  # noqa: E402


def main() -> None:
    name, ctrl = (sys.argv[1:3] + ["cueing_braking_mpc", "cascade"][len(sys.argv) - 1:])[:2]
    plan = prepare(load_scenario(ROOT / "scenarios" / f"{name}.toml"), [ctrl])
    rec = run_prepared(plan, [ctrl]).runs[0]
    r = rec.result
    hp = HydraulicParams()  # the default leg (the bundled cueing scenarios use it)
    a1, a2, beta = hp.cap_area_m2, hp.rod_area_m2, hp.bulk_modulus_pa
    stroke, dt = plan.platform.stroke_m, r.control_dt
    x = np.asarray(r.pos) - plan.platform.retracted_length_m
    kh = beta * (a1**2 / (hp.dead_volume_cap_m3 + a1 * x) + a2**2 / (hp.dead_volume_rod_m3 + a2 * (stroke - x)))
    half = stroke / 2
    kh_mid = beta * (a1**2 / (hp.dead_volume_cap_m3 + a1 * half) + a2**2 / (hp.dead_volume_rod_m3 + a2 * half))
    f_cab = rec.cueing["arrays"]["cue_f_platform"]
    ok = np.all(np.isfinite(f_cab), axis=1)
    sos = butter(4, 30.0, "highpass", fs=1.0 / dt, output="sos")
    hf = np.zeros_like(f_cab)
    hf[ok] = sosfiltfilt(sos, f_cab[ok], axis=0)
    hff = sosfiltfilt(sos, np.asarray(r.force), axis=0)
    felt = rec.cueing["metrics"]["felt"]["specific_force"]["rmse"]
    print(f"{name} / {ctrl}: felt f RMSE {felt:.3f} m/s^2, above 30 Hz {np.sqrt(np.mean(np.sum(hf[ok] ** 2, 1))):.3f} "
          f"m/s^2 RMS; stroke share {x.min() / stroke:.3f} ... {x.max() / stroke:.3f}; k_h mid-stroke {kh_mid:.3g} N/m")
    w = int(round(0.25 / dt))
    for k in range(0, r.t.size - w, w):
        s = slice(k, k + w)
        rms = np.sqrt(np.mean(np.sum(hf[s] ** 2, 1)))
        if not (rms > 0.5 or k % (8 * w) == 0):
            continue
        leg = int(np.argmax(np.std(hff[s], 0)))
        seg = hff[s, leg] - hff[s, leg].mean()
        spec = np.abs(np.fft.rfft(seg * np.hanning(seg.size)))
        peak = np.fft.rfftfreq(seg.size, dt)[int(np.argmax(spec))]
        print(f"  t {r.t[k]:5.2f} s: {rms:6.2f} m/s^2 at the head; leg {leg + 1} at share {x[s, leg].mean() / stroke:.3f}, "
              f"force {np.std(hff[s, leg]):7.0f} N RMS at {peak:4.0f} Hz, k_h {kh[s, leg].mean() / kh_mid:.2f} x mid, "
              f"|spool| <= {np.abs(np.asarray(r.spool)[s, leg]).max():.2f}")


if __name__ == "__main__":
    main()
