"""Energy and oil-volume audit of every bundled platform scenario (issue 16; docs/hydraulics.md 9.6).

    python benchmarks/energy_audit.py [--duration S] [--scenarios a,b] [--before-issue-16]
    python benchmarks/energy_audit.py --effects     # issue 16's rig effects on heave_sine, 0.25 s

Runs each scenario under its own controller for its full duration (or --duration seconds, the
disturbance events then moved inside as in tests/test_energy_audit.py) with
stewart.sim.energy_audit.EnergyAudit observing every physics step, and prints per scenario the
worst energy residual against its tolerance, the worst oil-volume residual per leg, and the main
totals. --before-issue-16 runs the old integration choices (HydraulicParams.before_issue_16).
The audit needs the readable loop: ~1 ms per physics step, ~25 s per 10 s scenario.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT / "tests") not in sys.path:
    sys.path.insert(0, str(ROOT / "tests"))

from test_energy_audit import audited_run, with_events_inside  # noqa: E402
from test_energy_audit_effects import EFFECTS, effect_scenario  # noqa: E402

from stewart.physics.hydraulic_params import CHOICES  # noqa: E402
from stewart.scenario.schema import load_scenario  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--scenarios", default="all")
    parser.add_argument("--before-issue-16", action="store_true")
    parser.add_argument("--effects", action="store_true", help="the rig effects of tests/test_energy_audit_effects.py")
    args = parser.parse_args(argv)
    if args.effects:
        effects()
        return
    paths = sorted((ROOT / "scenarios").glob("*.toml"))
    if args.scenarios != "all":
        wanted = set(args.scenarios.split(","))
        paths = [p for p in paths if p.stem in wanted]
    old = {k: v[1] for k, v in CHOICES.items()} if args.before_issue_16 else {}
    print("| scenario | s | energy residual [J] | tolerance [J] | ratio | volume residual [m^3] | "
          "supplied [J] | valve [J] | friction [J] | integrator [J] | coupling [J] | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    worst = (0.0, "")
    for path in paths:
        scenario = load_scenario(path)
        if scenario.kind != "platform":
            continue
        if args.duration is not None:
            scenario = with_events_inside(scenario, min(args.duration, scenario.duration_s))
        t0 = time.perf_counter()
        _, b = audited_run(dataclasses.replace(scenario), **old)
        wall = time.perf_counter() - t0
        tot = b.totals()
        ratio = b.worst_residual_j / b.tolerance_j
        worst = max(worst, (b.worst_residual_j, path.stem))
        print(f"| {path.stem} | {scenario.duration_s:g} | {b.worst_residual_j:.2e} | {b.tolerance_j:.2e} | "
              f"{ratio:.2f} | {b.worst_volume_residual_m3:.1e} | {tot['supplied']:.0f} | {tot['valve']:.0f} | "
              f"{tot['friction']:.1f} | {tot['integrator']:.3f} | {tot['coupling']:+.3f} | {wall:.0f} |",
              flush=True)
    print(f"\nworst energy residual: {worst[0]:.2e} J ({worst[1]})")


def effects() -> None:
    """Per rig effect (heave_sine, 0.15 s; cushions 0.25 s): the residual against its tolerance, the
    effect's own terms [J] at the end (each one's share of the balance), and the negative controls:
    the worst residual / tolerance with each term left out, or with the audit told the plant
    without the effect (play: no gap; saturation: unsaturated edges; temperature: the 40 degC
    [hydraulics])."""
    import math

    from test_energy_audit_effects import BASE

    from stewart.physics import mechanism_forces as mf
    from stewart.scenario.schema import parse_scenario
    from stewart.sim.energy_audit import EnergyAudit

    print("| effect | energy residual [J] | tolerance [J] | ratio | volume residual [m^3] | its terms [J] | "
          "ratio without it |")
    print("|---|---|---|---|---|---|---|")
    for name, (_, terms) in EFFECTS.items():
        audit = EnergyAudit()
        scenario = effect_scenario(name)
        _, b = audited_run(scenario, audit=audit)
        own = ", ".join(f"{t} {b.contribution(t)[-1]:+.3g}" for t in terms) or "(the flows' law)"
        controls = [f"{t}: {audit.balance(drop=(t,)).worst_residual_j / b.tolerance_j:.3g}" for t in terms]
        wrong = None
        if name == "play":
            c = audit.mechanism.c.copy()
            c[mf._HALF] = 0.0
            wrong = EnergyAudit(mechanism=c)
        elif name == "flow saturation":
            wrong = EnergyAudit(valve=dataclasses.replace(scenario.valve, max_edge_flow_m3_per_s=math.inf))
        elif name == "oil temperature":
            wrong = EnergyAudit(params=parse_scenario(BASE, "x.toml").hydraulics)
        if wrong is not None:
            _, w = audited_run(scenario, audit=wrong)
            controls.append(f"told without: {w.worst_residual_j / w.tolerance_j:.3g} "
                            f"(volume {w.worst_volume_residual_m3 / w.volume_tolerance_m3:.2g})")
        print(f"| {name} | {b.worst_residual_j:.2e} | {b.tolerance_j:.2e} | {b.worst_residual_j / b.tolerance_j:.2f} | "
              f"{b.worst_volume_residual_m3:.1e} | {own} | {'; '.join(controls)} |", flush=True)


if __name__ == "__main__":
    main()
