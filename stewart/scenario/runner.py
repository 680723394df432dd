"""From a validated scenario to finished runs and a report folder.

    plan = prepare(scenario, ["afsmc"])     # every check, before simulating (stewart.scenario.plan)
    outcome = run_prepared(plan, ["afsmc"])
    write_outcome(outcome, out_dir)

Dynamic validation (reachability, hold point, control period, controller parameters, model
overrides) happens in `prepare`, so a bad scenario fails before any simulation, with the file and
key in the message; every run reuses the plan's leg references and hold forces.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from stewart.core.errors import SimulationError
from stewart.output.metrics import judge_run
from stewart.output.report import RunRecord, write_report
from stewart.scenario.plan import RunPlan, prepare

__all__ = [
    "Outcome",
    "RunPlan",
    "judge",
    "prepare",
    "run_name",
    "run_prepared",
    "write_outcome",
]


@dataclass
class Outcome:
    prepared: RunPlan
    runs: list = field(default_factory=list)  # RunRecord
    failed: bool = False
    error: str | None = None
    findings: list = field(default_factory=list)  # plain statements for the report
    passed: bool = False  # every run is ok and meets every expectation (set by `judge`)


def judge(outcome: Outcome) -> Outcome:
    """Metrics and verdict of every run against the scenario's expectations (the user's
    specification of the platform, the same for every controller), each with its controller's own
    command limit; the outcome passes when every run does. The report writer writes these and
    decides nothing."""
    exp = outcome.prepared.scenario.expectations
    if exp.note and exp.note not in outcome.findings:
        outcome.findings.insert(0, exp.note)
    outcome.runs = [
        dataclasses.replace(rec, judgement=judge_run(
            rec.result, dict(exp.limits), t_start=exp.metrics_start_s, band_m=exp.band_m,
            u_max=1.0 if rec.u_max is None else rec.u_max))
        for rec in outcome.runs
    ]
    outcome.passed = (bool(outcome.runs) and not outcome.failed
                      and all(rec.judgement["passed"] for rec in outcome.runs))
    failing = [rec.name for rec in outcome.runs if not rec.judgement["passed"]]
    if failing and len(outcome.runs) > 1:
        line = f"not every run meets the expectations: {', '.join(failing)} fail"
        outcome.findings = [f for f in outcome.findings if not f.startswith("not every run meets")] + [line]
    return outcome


def run_prepared(prepared: RunPlan, controllers: list[str], *, progress=None, should_stop=None,
                 loop: str = "auto", series_sink=None) -> Outcome:
    """Simulate the scenario under each controller; a failed simulation keeps its partial data.
    Every run uses the plan's model, leg references and hold forces (computed once).

    should_stop: checked once per control step (and between runs); when it returns True the
    current run ends with status "interrupted" and no further run starts. loop: as
    stewart.sim.loop.simulate's (the same series either way; "fast" compiles a cold loop now).
    series_sink: a stewart.output.npz_stream.SeriesStream that writes the run's series while it is
    recorded (write_outcome(..., series_stream=) takes the file); one controller only."""
    if series_sink is not None and len(controllers) != 1:
        raise ValueError("series_sink streams the series of one run; give one controller")
    scenario = prepared.scenario
    outcome = Outcome(prepared=prepared)
    if scenario.kind == "single_channel":
        return _run_single_channel(prepared, controllers, progress, should_stop)
    for name in controllers:
        if outcome.runs and _stopped(should_stop):
            break
        params = prepared.controller_params(name)
        ctrl = prepared.controller(name, params)
        try:
            result = prepared.simulate(ctrl, progress=progress, should_stop=should_stop, loop=loop,
                                       series_sink=series_sink)
        except SimulationError as exc:
            result = exc.partial
            outcome.failed = True
            outcome.error = outcome.error or f"{name}: {exc}"
            if result is None:
                raise
        cue = None
        if prepared.cueing is not None:  # the motion felt against the vehicle's (docs/cueing.md)
            from stewart.output.cueing_metrics import cueing_record

            cue = cueing_record(prepared.cueing, result, prepared.trajectory)
        outcome.runs.append(RunRecord(name=run_name(name), controller=name, case=None, result=result,
                                      params=dict(params), u_max=_output_limit(ctrl), cueing=cue))
    return judge(outcome)


def _output_limit(controller) -> float:
    """The controller's own command limit [-] (Controller.u_max), for the saturation share."""
    return float(getattr(controller, "u_max", 1.0))


def _stopped(should_stop) -> bool:
    return should_stop is not None and bool(should_stop())


def run_name(controller: str) -> str:
    """A report-safe run name for a controller name ('pkg.mod:Class' -> 'pkg.mod.Class')."""
    return controller.replace(":", ".").replace("/", ".")


def _run_single_channel(prepared: RunPlan, controllers: list[str], progress, should_stop=None) -> Outcome:
    """The paper's eq. 23/24 channel: every controller on every case of the scenario."""
    from stewart.sim.single_channel import simulate_single_channel

    scenario = prepared.scenario
    dt = prepared.control_dt_s
    outcome = Outcome(prepared=prepared)
    total = len(controllers) * len(scenario.single_channel.cases)
    done = 0
    for name in controllers:
        params = prepared.controller_params(name)
        for case in scenario.single_channel.cases:
            if outcome.runs and _stopped(should_stop):  # between runs: each is a few seconds
                break
            ctrl = prepared.controller(name, params)
            result = simulate_single_channel(ctrl, case, scenario.duration_s, dt)
            outcome.runs.append(
                RunRecord(name=f"{run_name(name)}/{case.name}", controller=name, case=case.name,
                          result=result, params=params, u_max=_output_limit(ctrl))
            )
            done += 1
            if progress is not None:
                progress(done, total)
    from stewart.output.paper_findings import reproduction_findings

    outcome.findings = reproduction_findings(
        {(r.controller, r.case): r.result for r in outcome.runs},
        band_m=scenario.expectations.band_m,
    )
    primary = outcome.runs[0].result
    outcome.failed = primary.status == "failed"
    if outcome.failed:
        outcome.error = f"{outcome.runs[0].name}: {primary.error}"
    return judge(outcome)


def write_outcome(outcome: Outcome, out_dir: Path, *, overwrite: bool = False, figures: bool = True,
                  **options) -> Path:
    """The report folder of `outcome` (stewart.output.report.write_report); options: compress,
    detail_figures, progress, should_stop, series_stream (write_report's)."""
    scenario = outcome.prepared.scenario
    exp = scenario.expectations
    return write_report(
        out_dir,
        scenario_name=scenario.name,
        description=scenario.description,
        runs=outcome.runs,
        seed=scenario.seed,
        expectations=dict(exp.limits),
        t_start_s=exp.metrics_start_s,
        band_m=exp.band_m,
        overwrite=overwrite,
        scenario_text=scenario.text,
        model_info=outcome.prepared.model_info if outcome.prepared.platform is not None else None,
        findings=outcome.findings,
        figures=figures,
        **options,
    )
