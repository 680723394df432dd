"""Running the OMCT: one simulation per input axis and frequency of the whole chain (the
scenario's cueing, controller, hydraulics and rigid body), the felt response at the reference
point (MuJoCo's accelerometer and gyro), and the check: the washout's closed form times the
platform's measured response in the same run.

Per run: the vehicle's input is a sine of the input axis (specific force about rest, or angular
rate) faded in over FADE (at least one period, a minimum-jerk window), then SETTLE, then a window
of whole periods (at least WINDOW_MIN_S). Over the window the fundamentals of the input x, the
output y and every commanded and achieved pose offset are fitted (least squares, with an offset):
gain |Y|/|X|, phase arg(Y/X) [deg], coherence |Y|^2/2 over the output's variance (the share of the
output at the input's frequency: 1 for a linear, noiseless response).

Prediction (classical washout only): the closed form (stewart.cueing.classical_response) gives the
commanded pose offsets per unit input; each is multiplied by the platform's measured response of
that degree of freedom in the run (achieved over commanded fundamental); the felt cue follows
from the achieved pose with the same linearisation (f = s^2 p + s^2 (beta x r) - g (pitch, -roll,
0), omega = s beta). It differs from the measurement by what the linearisation leaves out, the
cueing's sampling (half a period of delay) and the sensors' one physics step.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stewart.core.errors import ConfigError, ScenarioError, SimulationError
from stewart.cueing import (
    VehicleMotion,
    classical_response,
    cueing_trajectory,
    parse_cueing,
    platform_limits,
)
from stewart.cueing.vehicle import GRAVITY_M_S2
from stewart.output.cueing_metrics import ACCEL_SENSOR, GYRO_SENSOR
from stewart.output.folders import OMCT
from stewart.scenario.freqresp import DOFS
from stewart.scenario.omct import design
from stewart.scenario.plan import prepare
from stewart.scenario.qualify import analysis
from stewart.scenario.qualify.battery import dof_envelope, quiet_scenario
from stewart.scenario.schema import MAX_MEMORY_BYTES, memory_estimate_bytes

__all__ = ["SCHEMA", "OmctPlan", "OmctRun", "plan_omct", "run_omct"]

SCHEMA = OMCT.schema

FADE_MIN_S, SETTLE_S, WINDOW_MIN_S = 8.0, 8.0, 5.0  # [s]: the washout's slowest pole is w_b = 0.25 rad/s
ROWS_PER_S = 40_000.0  # control rows per second of one core (as the qualification's estimate)
PREPARE_S_PER_S = 0.035  # [s] of set-up per simulated second (leg references, reference forces)


@dataclass(frozen=True)
class OmctRun:
    input: str
    omega_rad_s: float
    amplitude: float
    fade_s: float
    t_start: float
    duration_s: float


@dataclass(frozen=True)
class OmctPlan:
    scenario: object
    controller: str
    params: dict
    spec: object  # stewart.cueing.CueingSpec
    tests: tuple[str, ...]
    runs: tuple[OmctRun, ...]
    control_dt_s: float
    period_s: float
    home_position: tuple
    limits: object
    quick: bool

    @property
    def simulated_s(self) -> float:
        return float(sum(r.duration_s for r in self.runs))

    @property
    def memory_bytes(self) -> float:
        worst = max(r.duration_s for r in self.runs)
        return memory_estimate_bytes("platform", worst, self.control_dt_s)

    @property
    def estimate_s(self) -> float:
        return self.simulated_s * (1.0 / self.control_dt_s / ROWS_PER_S + PREPARE_S_PER_S)


def plan_omct(scenario, controller: str, *, params: dict | None = None, tests=tuple(design.TESTS),
              quick: bool = False) -> OmctPlan:
    """Every check before any run: a platform scenario with [cueing] (its algorithm, parameters,
    reference point and period), known tests, the memory of the longest run."""
    if scenario.kind != "platform" or scenario.cueing is None:
        raise ConfigError(f"{scenario.path}: omct needs a platform scenario with a [cueing] section (its algorithm, "
                          "parameters and reference point are the chain under test); give one, e.g. "
                          "cueing_lane_change")
    bad = [t for t in tests if t not in design.TESTS]
    if bad or not tests:
        raise ConfigError(f"OMCT test(s) {', '.join(bad) or '(none)'}: valid are {', '.join(design.TESTS)}")
    tests = tuple(t for t in design.TESTS if t in tests)
    try:
        spec = parse_cueing(dict(scenario.cueing), base_dir=Path(scenario.path).parent, data_dirs=scenario.data_dirs)
    except ConfigError as exc:
        raise exc.within("cueing", path=scenario.path) from None
    hold = quiet_scenario(scenario, {"type": "hold"}, 1.0)
    plan = prepare(dataclasses.replace(hold, cueing=None), [controller],
                   params={controller: params} if params else None)
    ctrl = plan.controller(controller)
    env = {dof: dof_envelope(plan, hold, dof, float(getattr(ctrl, "u_max", 1.0))) for dof in DOFS}
    sizing = dict(spec.params) if spec.algorithm == "classical" else {}
    w = design.frequencies(quick)
    runs = []
    for axis in sorted({design.TESTS[t].input for t in tests}, key=design.INPUTS.index):
        amp = design.amplitudes(axis, w, sizing, spec.reference_point_m, env)
        for wk, ak in zip(w, amp):
            period = 2 * math.pi / wk
            fade = max(period, FADE_MIN_S)
            window = period * max(1, math.ceil(WINDOW_MIN_S / period - 1e-9))
            # 10 ms past the window: the last row lands at or after its end whatever the rounding
            runs.append(OmctRun(axis, float(wk), float(ak), fade, fade + SETTLE_S, fade + SETTLE_S + window + 0.01))
    period_s = spec.period_s or (plan.control_dt_s if spec.algorithm == "classical" else 0.01)
    out = OmctPlan(scenario=scenario, controller=controller, params=dict(params or {}), spec=spec, tests=tests,
                   runs=tuple(runs), control_dt_s=plan.control_dt_s, period_s=period_s,
                   home_position=tuple(plan.platform.home_position),
                   limits=platform_limits(plan.platform, scenario.hydraulics, mechanical=scenario.mechanical_limits),
                   quick=quick)
    if out.memory_bytes > MAX_MEMORY_BYTES:
        raise ConfigError(f"{scenario.path}: the OMCT's longest run ({max(r.duration_s for r in runs):.4g} s) needs "
                          f"about {out.memory_bytes / 2**30:.3g} GiB, above {MAX_MEMORY_BYTES / 2**30:g} GiB; give "
                          "a longer control_dt_s or use --quick")
    return out


def _vehicle(run: OmctRun, dt: float) -> VehicleMotion:
    t = np.arange(math.floor(run.duration_s / dt + 1e-9) + 2) * dt
    u = np.clip(t / run.fade_s, 0.0, 1.0)
    window = u**3 * (10.0 + u * (-15.0 + 6.0 * u))  # minimum-jerk fade-in
    x = run.amplitude * window * np.sin(run.omega_rad_s * t)
    f = np.zeros((t.size, 3))
    f[:, 2] = GRAVITY_M_S2
    w = np.zeros((t.size, 3))
    k = "xyz".index(run.input[-1])
    (f if run.input.startswith("f") else w)[:, k] += x
    return VehicleMotion(t, f, w, name=f"OMCT {run.input} {run.omega_rad_s:.3f} rad/s")


def _fit(t, x, omega) -> complex:
    """The complex amplitude c of x ~ offset + Re(c e^{j w t}) (least squares)."""
    basis = np.column_stack([np.cos(omega * t), -np.sin(omega * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(c[0], c[1])


def _coherence(t, y, omega) -> float:
    c = _fit(t, y, omega)
    var = float(np.var(y))
    return float(min(1.0, abs(c) ** 2 / 2.0 / var)) if var > 0 else 0.0


def _one(p: OmctPlan, run: OmctRun, should_stop):
    """{test: (gain, phase, coherence, predicted complex or None)} of one run; None when interrupted."""
    traj = cueing_trajectory(_vehicle(run, p.period_s), p.spec.algorithm, p.spec.params, period_s=p.period_s,
                             duration_s=run.duration_s, home_position=p.home_position,
                             reference_point_m=p.spec.reference_point_m, limits=p.limits)
    sc = quiet_scenario(p.scenario, {"type": "hold"}, run.duration_s)
    try:
        plan = prepare(sc, [p.controller], params={p.controller: p.params} if p.params else None, trajectory=traj)
    except ScenarioError as exc:
        return {"error": str(exc)}
    try:
        r = plan.simulate(plan.controller(p.controller), duration_s=run.duration_s, should_stop=should_stop)
    except SimulationError as exc:
        return {"error": f"the simulation failed: {exc}"}
    if r.status == "interrupted":
        return None
    t = np.asarray(r.t)
    sel = analysis.whole_periods(t, run.t_start, run.omega_rad_s / (2 * math.pi))
    tw = t[sel]
    x_in = _fit(tw, run.amplitude * np.sin(run.omega_rad_s * tw), run.omega_rad_s)
    sens, layout = np.asarray(r.sensordata), r.sensors
    a, g = layout[ACCEL_SENSOR][0], layout[GYRO_SENSOR][0]
    felt = {"f": sens[sel, a:a + 3] - np.array([0.0, 0.0, GRAVITY_M_S2]), "omega": sens[sel, g:g + 3]}
    pose0 = np.asarray(plan.references.pose[0])
    achieved = analysis.pose_offsets(np.asarray(r.pose)[sel], pose0)
    commanded = analysis.pose_offsets(np.asarray(r.pose_ref)[sel], pose0)
    h_platform = {}
    for i, dof in enumerate(DOFS):
        cmd = _fit(tw, commanded[:, i], run.omega_rad_s)
        if abs(cmd) > 1e-9:  # a commanded degree of freedom: its measured response
            h_platform[dof] = _fit(tw, achieved[:, i], run.omega_rad_s) / cmd
    predicted = _predict(p, run, h_platform) if p.spec.algorithm == "classical" else {}
    out = {}
    for name in p.tests:
        test = design.TESTS[name]
        if test.input != run.input:
            continue
        kind, which = test.output
        y = achieved[:, DOFS.index(which)] if kind == "angle" else felt[kind][:, which]
        h = _fit(tw, y, run.omega_rad_s) / x_in
        out[name] = (float(abs(h)), math.degrees(math.atan2(h.imag, h.real)), _coherence(tw, y, run.omega_rad_s),
                     predicted.get(name))
    return out


def _predict(p: OmctPlan, run: OmctRun, h_platform: dict) -> dict:
    """The closed-form washout times the measured platform (module docstring), per test of the run."""
    w = run.omega_rad_s
    resp = classical_response([w], p.spec.params, p.spec.reference_point_m)
    s = 1j * w
    pose = np.array([resp.get(dof, run.input)[0] * h_platform.get(dof, 1.0) for dof in DOFS])
    beta, pos = pose[3:], pose[:3]
    r = np.asarray(p.spec.reference_point_m, dtype=float)
    lever = s * s * np.cross(beta, r)
    f = s * s * pos + lever - GRAVITY_M_S2 * np.array([beta[1], -beta[0], 0.0])
    out = {}
    for name in p.tests:
        test = design.TESTS[name]
        if test.input != run.input:
            continue
        kind, which = test.output
        out[name] = (pose[DOFS.index(which)] if kind == "angle" else f[which] if kind == "f" else s * beta[which])
    return out


def _washout(p: OmctPlan, name: str, w) -> np.ndarray | None:
    if p.spec.algorithm != "classical":
        return None
    test = design.TESTS[name]
    kind, which = test.output
    resp = classical_response(w, p.spec.params, p.spec.reference_point_m)
    out = {"f": ("f_x", "f_y", "f_z"), "omega": ("omega_x", "omega_y", "omega_z")}
    key = which if kind == "angle" else out[kind][which]
    return resp.get(key, test.input)


def run_omct(p: OmctPlan, *, progress=None, should_stop=None) -> dict:
    """omct.json's content (docs/cueing.md "OMCT"); a signal ends it after the runs finished."""
    results: dict[tuple, dict] = {}
    errors, status = [], "done"
    for n, run in enumerate(p.runs):
        if should_stop is not None and should_stop():
            status = "interrupted"
            break
        res = _one(p, run, should_stop)
        if res is None:
            status = "interrupted"
            break
        if "error" in res:
            errors.append({"input": run.input, "omega_rad_s": run.omega_rad_s, "error": res["error"]})
        else:
            results[(run.input, run.omega_rad_s)] = res
        if progress is not None:
            progress(n + 1, len(p.runs), run)
    tests = {}
    for name in p.tests:
        test = design.TESTS[name]
        mine = [r for r in p.runs if r.input == test.input and (r.input, r.omega_rad_s) in results]
        w = np.array([r.omega_rad_s for r in mine])
        rows = [results[(r.input, r.omega_rad_s)][name] for r in mine]
        entry = {"label": test.label, "input": test.input, "unit": test.unit,
                 "frequency_rad_s": w.tolist(), "input_amplitude": [r.amplitude for r in mine],
                 "gain": [row[0] for row in rows], "phase_deg": _unwrap([row[1] for row in rows]),
                 "coherence": [row[2] for row in rows]}
        pred = [row[3] for row in rows]
        if pred and all(v is not None for v in pred):
            entry["predicted_gain"] = [float(abs(v)) for v in pred]
            entry["predicted_phase_deg"] = _unwrap([math.degrees(math.atan2(v.imag, v.real)) for v in pred])
        wash = _washout(p, name, w) if len(w) else None
        if wash is not None:
            entry["washout_gain"] = np.abs(wash).tolist()
            entry["washout_phase_deg"] = _unwrap(np.degrees(np.angle(wash)).tolist())
        tests[name] = entry
    return {"schema": SCHEMA, "status": status, "scenario": p.scenario.name, "controller": p.controller,
            "params": p.params, "algorithm": p.spec.algorithm, "cueing_params": dict(p.spec.params),
            "reference_point_m": list(p.spec.reference_point_m), "cueing_period_s": p.period_s,
            "control_dt_s": p.control_dt_s, "quick": p.quick,
            "frequencies_rad_s": design.frequencies(p.quick).tolist(),
            "runs": {"planned": len(p.runs), "done": len(results) + len(errors), "simulated_s": p.simulated_s},
            "tests": tests, "errors": errors,
            "methods": {"fade_min_s": FADE_MIN_S, "settle_s": SETTLE_S, "window_min_s": WINDOW_MIN_S,
                        "limit_share": design.LIMIT_SHARE, "workspace_share": design.WORKSPACE_SHARE,
                        "amplitude_cap": design.AMPLITUDE_CAP}}


def _unwrap(deg: list[float]) -> list[float]:
    return np.degrees(np.unwrap(np.radians(np.asarray(deg, dtype=float)))).tolist() if deg else []


