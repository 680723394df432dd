"""The before/after figures of issue 16's four defects and the supply lag (docs/hydraulics.md 9).

    python benchmarks/issue16_figures.py [--only cavitation,pressure,friction,slew,supply] [--heavy-modes]

before = HydraulicParams.before_issue_16() (end-of-step chamber volume, cavitated oil lost, viscous
friction as MuJoCo joint damping) and the old 83.3 1/s slew; after = the defaults. About 2 min
(--heavy-modes: the six modes of the heavy off-centre payload, 1 min more).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT / "tests") not in sys.path:
    sys.path.insert(0, str(ROOT / "tests"))

from test_physics_oil import blocked_chamber_cycles  # noqa: E402

from stewart.physics.hydraulic_params import HydraulicParams  # noqa: E402
from stewart.physics.oil import OilParams  # noqa: E402
from stewart.physics.platform_model import load_platform  # noqa: E402
from stewart.physics.valve import D633_SLEW_RATE_PER_S, full_stroke_time_s  # noqa: E402
from stewart.sim.free_oscillation import energy_trend, free_oscillation_energy  # noqa: E402
from stewart.sim.modal import heave_free_decay, mode_free_decays  # noqa: E402

OLD, NEW = HydraulicParams.before_issue_16(), HydraulicParams()
HEAVY = dict(payload_mass_kg=2500.0, payload_com_m=(0.3, 0.0, 0.3575))


def cavitation() -> None:
    print("\n## Defect 1: blocked chamber 2 MPa, 4 mm out and back, five cycles (0.5 ms)")
    print("| floor | cavity [mL] | p1 after cycles 1..5, before [MPa] | after [MPa] |\n|---|---|---|---|")
    for label, oil in (("-0.09 MPa", OilParams()), ("0 Pa", None)):
        old, cav = blocked_chamber_cycles(OLD, oil)
        new, _ = blocked_chamber_cycles(NEW, oil)
        print(f"| {label} | {cav * 1e6:.2f} | {', '.join(f'{p / 1e6:.4f}' for p in old[:, 0])} | "
              f"{', '.join(f'{p / 1e6:.4f}' for p in new[:, 0])} (max error {np.max(np.abs(new / 2e6 - 1)):.1e}) |")


def pressure() -> None:
    print("\n## Defect 2: aerated blocked-chamber cycle (0.5 % air), p1 after one cycle / 2 MPa - 1")
    print("| step | before | after |\n|---|---|---|")
    oil = OilParams(air_fraction=0.005)
    for dt in (1e-3, 5e-4, 2.5e-4):
        row = [blocked_chamber_cycles(p, oil, cycles=1, dt=dt)[0][0, 0] / 2e6 - 1 for p in (OLD, NEW)]
        print(f"| {dt * 1e3:g} ms | {row[0]:+.3e} | {row[1]:+.3e} |")
    print("\n## Defect 2: lossless free oscillation, energy trend over 2 s [J/s]")
    print("| step | nominal before | nominal after | heavy before | heavy after |\n|---|---|---|---|---|")
    for dt in (1e-4, 5e-4, 1e-3, 2e-3):
        row = []
        for payload in ({}, HEAVY):
            platform = load_platform(timestep_s=dt, **payload)
            for p in (OLD, NEW):
                row.append(energy_trend(*free_oscillation_energy(platform, p, duration_s=2.0)))
        print(f"| {dt * 1e3:g} ms | {row[0]:+.3f} | {row[1]:+.4f} | {row[2]:+.3f} | {row[3]:+.4f} |", flush=True)


def friction(heavy_modes: bool) -> None:
    print("\n## Defect 3: heave free decay (Coulomb and Stribeck off), f [Hz], damping ratio")
    print("| step | joint damping (before) | explicit (after) |\n|---|---|---|")
    strip = dict(coulomb_friction_n=0.0, static_friction_n=0.0)
    for dt in (1e-4, 5e-4, 1e-3, 2e-3):
        platform = load_platform(timestep_s=dt, slide_frictionloss_n=0.0)
        fits = [heave_free_decay(platform, p.replace(**strip))[0] for p in (OLD, NEW)]
        print(f"| {dt * 1e3:g} ms | " + " | ".join(f"{f.frequency_hz:.3f}, {f.damping_ratio:.5f}" for f in fits)
              + " |", flush=True)
    if heavy_modes:
        print("\n## Defect 3: six modes, heavy off-centre payload, damping ratios")
        for dt in (1e-4, 2e-3):
            platform = load_platform(timestep_s=dt, slide_frictionloss_n=0.0, **HEAVY)
            for label, p in (("before", OLD), ("after", NEW)):
                _, fits = mode_free_decays(platform, p.replace(**strip))
                print(f"| {dt * 1e3:g} ms | {label} | " + " / ".join(f"{f.frequency_hz:.2f} Hz {f.damping_ratio:.4f}"
                                                                      for f in fits) + " |", flush=True)


def slew() -> None:
    print("\n## Defect 4: 0 -> 100 % spool step (80 Hz, 0.7), closed form")
    w, z = NEW.spool_omega_rad_s, NEW.spool_damping_ratio
    for label, s in (("before, 1/12 ms", 1 / 0.012), ("after, default", D633_SLEW_RATE_PER_S)):
        print(f"| {label} | {s:.2f} 1/s | 100 % at {full_stroke_time_s(s, w, z) * 1e3:.3f} ms |")


def supply() -> None:
    from stewart.scenario.runner import prepare, run_prepared
    from stewart.scenario.schema import load_scenario

    print("\n## The supply one step late: limited_pump, afsmc, 0.5 ms")
    s = load_scenario(ROOT / "scenarios" / "limited_pump.toml")
    for label, sup in (("limited_pump", s.supply),
                       ("no accumulator", dataclasses.replace(s.supply, accumulator_volume_m3=0.0))):
        r = run_prepared(prepare(dataclasses.replace(s, supply=sup), ["afsmc"]), ["afsmc"]).runs[0].result
        dps = np.abs(np.diff(r.supply_pressure))
        gap = np.minimum(r.supply_pressure[:, None] - r.p1, r.supply_pressure[:, None] - r.p2)
        rel = dps[:, None] / (2 * np.maximum(gap[:-1], 1e5))
        print(f"| {label} | max change per step {dps.max() / 1e3:.2f} kPa (99 %: {np.percentile(dps, 99) / 1e3:.2f}) "
              f"| legs' flow error <= {rel.max():.2e} | supply {r.supply_pressure.min() / 1e6:.2f}-"
              f"{r.supply_pressure.max() / 1e6:.2f} MPa |", flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="cavitation,pressure,friction,slew,supply")
    parser.add_argument("--heavy-modes", action="store_true")
    args = parser.parse_args(argv)
    parts = set(args.only.split(","))
    if "cavitation" in parts:
        cavitation()
    if "pressure" in parts:
        pressure()
    if "friction" in parts:
        friction(args.heavy_modes)
    if "slew" in parts:
        slew()
    if "supply" in parts:
        supply()


if __name__ == "__main__":
    main()
