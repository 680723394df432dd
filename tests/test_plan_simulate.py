"""Every command simulates a plan through RunPlan.simulate, which passes the scenario's whole plant:
before it, freqresp, tune, qualify and omct each wrote their own simulate() call and left out some
of the plant (latency, [valve] [oil] [supply] [cushion] [hose] [oil_temperature]): freqresp and
tune ran with the default latency and the ideal valve whatever the scenario said."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest import scenario_path

import stewart.scenario.plan as plan_module
from stewart.scenario.plan import prepare
from stewart.scenario.schema import load_scenario

SRC = Path(__file__).resolve().parents[1] / "stewart"


def test_plan_simulate_passes_every_plant_model_and_the_latency(monkeypatch):
    scenario = load_scenario(scenario_path("heave_sine")).with_settings({
        "control_latency_s": 2e-3, "valve.spool_slew_rate_per_s": 50.0, "oil.air_fraction": 0.005,
        "duration_s": 1.5})
    plan = prepare(scenario, ["pff"])
    seen = {}

    def fake(platform, trajectory, controller, **kwargs):
        seen.update(kwargs)
        return "result"

    monkeypatch.setattr(plan_module, "simulate", fake)
    assert plan.simulate(plan.controller("pff")) == "result"
    assert seen["control_latency_s"] == pytest.approx(2e-3)
    assert seen["duration_s"] == pytest.approx(1.5)
    for key in ("valve", "oil", "supply", "cushion", "hose", "oil_temperature", "hydraulics", "disturbances"):
        assert seen[key] is getattr(scenario, key), key
    assert seen["valve"] is not None and seen["oil"] is not None
    assert seen["references"] is plan.references and seen["hold_forces_n"] is plan.hold_forces_n


def _direct_simulate_calls(path: Path) -> list[int]:
    """Lines where `path` calls stewart.sim.loop.simulate by name (imported from the loop)."""
    tree = ast.parse(path.read_text())
    imported = any(isinstance(n, ast.ImportFrom) and n.module == "stewart.sim.loop"
                   and any(a.name == "simulate" for a in n.names) for n in ast.walk(tree))
    if not imported:
        return []
    return [n.lineno for n in ast.walk(tree)
            if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "simulate"]


def test_no_command_builds_its_own_simulate_call():
    """Above the sim layer only plan.py calls simulate(); the others go through RunPlan.simulate."""
    offenders = {}
    for layer in ("scenario", "sweep", "cli"):
        for path in (SRC / layer).rglob("*.py"):
            if path.name == "plan.py":
                continue
            lines = _direct_simulate_calls(path)
            if lines:
                offenders[str(path.relative_to(SRC))] = lines
    assert not offenders, offenders
