"""Equal tuning of any controller: the same trials, training scenarios and objective for every law.

    result = tune(scenarios, "cascade", trials=40, study_path=out / "study.sqlite3", seed=0)
    write_params_file(out / "params.toml", {"cascade": result.best_params}, comment=...)

    tuning = prepare_tuning(scenarios, "cascade")      # every check, before anything is written
    result = run_tuning(tuning, trials=40, study_path=path, should_stop=signals.should_stop)

Search: Optuna's TPE sampler (seeded) over the gains the controller class declares in
`tunable_parameters()` (name -> (low, high, "log" | "linear")). The study lives in SQLite
(`study_path`), named after the controller, so an interrupted tune resumes and several workers can
share one file; `trials` is the number of finished trials the study should hold (a resumed study
runs only the missing ones). The first trial is the controller's leg defaults (clipped into the
ranges), so the tuned result is never worse than the default on the training set; it is checked
on every training plant before anything is written. The study file, what it was made for and
trials cut short: stewart.scenario.tune_study. Parameter files: stewart.scenario.params_files.

Objective (lower is better) [mm]:
    J = max over training scenarios of the worst-leg RMS over the scenario's metrics window
        + 10 mm x the largest per-leg saturation share (a saturated valve is a design failure)
        + 100 mm if the hold-and-kick test fails (hold the start pose of the first training scenario,
          2 kN x-pulse of 10 ms at 0.5 s, 3 s: the deviation in the last 0.5 s must be below 10 %
          of the peak after the kick and its peak-to-peak below 5 um, i.e. no oil-column limit cycle;
          with the rig's sensors, whose noise keeps the hold jittering, the kick's remaining
          response is the difference to the same hold without the kick (the same noise), and the
          peak-to-peak limit is 20 um, still far below an oil-column limit cycle's millimetres)
        + 1000 mm for a failed (diverged) run, or for gains the controller refuses on a plant.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.errors import ParameterError
from controllers.registry import tunable_parameters
from stewart.core.errors import ConfigError, SimulationError
from stewart.output.metrics import result_metrics
from stewart.scenario.params_files import load_params_file, write_params_file
from stewart.scenario.plan import prepare
from stewart.scenario.tune_study import (
    TrialStopped,
    check_study_file,
    open_study,
    storage_failure,
    study_record,
)
from stewart.sim.disturbances import Disturbances, WrenchPulse

__all__ = [
    "OBJECTIVE",
    "TuneResult",
    "Tuning",
    "hold_and_kick",
    "load_params_file",
    "objective_terms",
    "prepare_tuning",
    "run_tuning",
    "tune",
    "write_params_file",
]

KICK = WrenchPulse(start_s=0.5, duration_s=0.01, force_n=(2000.0, 0.0, 0.0))
KICK_DURATION_S = 3.0
PENALTY_SATURATION_MM = 10.0
PENALTY_KICK_MM = 100.0
# [m] peak-to-peak of the hold in the last 0.5 s: exact signals (a decaying loop is far below) and
# the rig's sensors (their noise keeps the legs jittering: 0.1-7.3 um measured with the defaults).
KICK_P2P_EXACT_M = 5e-6
KICK_P2P_SENSED_M = 20e-6
PENALTY_FAILED_MM = 1000.0
# The objective as a study records it (stewart.scenario.tune_study): a study continues only with it.
OBJECTIVE = {"J_mm": "max over training scenarios of the worst-leg RMS + saturation + kick + failure penalties",
             "saturation_mm": PENALTY_SATURATION_MM, "kick_mm": PENALTY_KICK_MM, "failed_mm": PENALTY_FAILED_MM,
             "kick_test": {"force_n": list(KICK.force_n), "start_s": KICK.start_s, "duration_s": KICK.duration_s,
                           "run_s": KICK_DURATION_S,
                           "p2p_exact_m": KICK_P2P_EXACT_M, "p2p_sensed_m": KICK_P2P_SENSED_M}}


@dataclass
class TuneResult:
    controller: str
    best_params: dict
    best_value_mm: float | None  # None when no trial finished
    default_value_mm: float | None
    n_trials: int
    study_path: Path
    interrupted: bool = False  # Ctrl-C / SIGTERM stopped the study (the trial cut short is FAILED)
    study_error: str | None = None  # the study file could not be written (the disk filled): the trials so far


@dataclass
class Tuning:
    """A tuning whose every check passed (prepare_tuning): the plans, the space, the first trial."""

    name: str
    scenarios: list
    plans: list
    hold_plan: object
    space: dict
    defaults: dict
    kick: bool
    record: dict = field(default_factory=dict)

    @property
    def study_name(self) -> str:
        return f"stewart-tune-{self.name}"


def _run(plan, name, params, duration_s=None, disturbances=None, should_stop=None):
    sc = plan.scenario
    ctrl = plan.controller(name, params)
    r = plan.simulate(ctrl, duration_s=duration_s or sc.duration_s, disturbances=disturbances,
                      should_stop=should_stop)
    if should_stop is not None and should_stop():
        raise TrialStopped()
    return r, ctrl


_REFUSED = (ConfigError, ParameterError)  # gains the controller refuses on this plant


def hold_and_kick(plan, name: str, params: dict, should_stop=None) -> tuple[bool, dict]:
    """(passed, figures) of the hold-and-kick stability test on a hold plan (module docstring)."""
    try:
        r, _ = _run(plan, name, params, should_stop=should_stop)
    except (SimulationError, *_REFUSED) as exc:
        return False, {"error": " ".join(str(exc).split())}
    t, e = r.t, r.pos - r.ref
    end = t[-1]
    e_inf = e[t >= end - 0.5].mean(axis=0)
    dev = np.abs(e - e_inf)
    after = dev[(t >= KICK.start_s) & (t < KICK.start_s + 0.5)].max(axis=0)
    last = t >= end - 0.5
    p2p_limit = KICK_P2P_EXACT_M
    if plan.scenario.disturbances.sensor.ideal:
        left = dev[last].max(axis=0)
    else:  # the kick's remaining response: against the same hold without it, with the same noise
        try:
            quiet, _ = _run(plan, name, params,
                            disturbances=dataclasses.replace(plan.scenario.disturbances, wrenches=()))
        except SimulationError as exc:
            return False, {"error": str(exc)}
        left = np.abs(e - (quiet.pos - quiet.ref))[last].max(axis=0)
        p2p_limit = KICK_P2P_SENSED_M
    ratio = float((left / np.maximum(after, 1e-9)).max())
    p2p = float(np.ptp(e[last], axis=0).max())
    passed = ratio < 0.1 and p2p < p2p_limit and bool(np.all(np.abs(e_inf) < 0.25e-3))
    return passed, {"decay_ratio": ratio, "p2p_last_m": p2p, "offset_max_m": float(np.abs(e_inf).max())}


def objective_terms(plans, hold_plan, name: str, params: dict, should_stop=None) -> dict:
    """Each term of the objective for one parameter set (module docstring); 'value' is J [mm]."""
    rms, sat, failed = [], 0.0, False
    for plan in plans:
        try:
            r, ctrl = _run(plan, name, params, should_stop=should_stop)
        except (SimulationError, *_REFUSED):
            failed = True
            continue
        m = result_metrics(r, t_start=plan.scenario.expectations.metrics_start_s,
                           u_max=float(getattr(ctrl, "u_max", 1.0)))
        rms.append(max(c["rms_error_m"] for c in m["channels"]) * 1e3)
        sat = max(sat, max(c["saturation_fraction"] for c in m["channels"]))
    kick_ok, kick = hold_and_kick(hold_plan, name, params, should_stop) if hold_plan is not None else (True, {})
    value = (max(rms) if rms else 0.0) + PENALTY_SATURATION_MM * sat
    value += 0.0 if kick_ok else PENALTY_KICK_MM
    value += PENALTY_FAILED_MM if failed else 0.0
    return {"value": float(value), "worst_leg_rms_mm": rms, "saturation": sat, "kick_passed": kick_ok,
            "kick": kick, "failed": failed}


def _hold_plan(scenario, name):
    hold = dataclasses.replace(
        scenario, trajectory={"type": "hold"}, duration_s=KICK_DURATION_S,
        disturbances=Disturbances(wrenches=(KICK,), sensor=scenario.disturbances.sensor))
    return prepare(hold, [name])


def default_values(plan, name: str) -> dict:
    """The controller's effective leg-default values of its tunable parameters."""
    ctrl = plan.controller(name, plan.controller_params(name))
    out = {}
    for pname, (lo, hi, _) in tunable_parameters(name).items():
        value = getattr(ctrl, pname, None)
        if isinstance(value, (int, float, np.floating)) and math.isfinite(float(value)):
            out[pname] = float(min(max(float(value), lo), hi))
    return out


def prepare_tuning(scenarios, name: str, *, kick: bool = True) -> Tuning:
    """Every check of a tuning before anything is written: Optuna installed, a search space, each
    training plan, and the first trial (the leg defaults in the ranges) accepted on every plant;
    ConfigError naming the scenario otherwise."""
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise ConfigError("stewart tune needs Optuna, which is not installed; install it with "
                          "pip install 'stewart-hydraulic[tune]' (or pip install optuna)") from None
    space = tunable_parameters(name)
    if not space:
        raise ConfigError(f"controller {name!r} declares no tunable parameters (tunable_parameters); choose "
                          "another --controller")
    scenarios = list(scenarios)
    plans = [prepare(sc, [name]) for sc in scenarios]
    hold_plan = _hold_plan(scenarios[0], name) if kick else None
    defaults = default_values(plans[0], name)
    for plan in plans + ([hold_plan] if hold_plan is not None else []):
        try:
            plan.controller(name, {**plans[0].controller_params(name), **defaults})
        except _REFUSED as exc:
            raise ConfigError(f"--controller {name}: its first trial (its defaults within the tuning ranges) is "
                              f"refused on scenario {plan.scenario.name} ({' '.join(str(exc).split())}); this "
                              "controller's tuning ranges do not fit that plant") from None
    record = study_record(name, scenarios, space, {**OBJECTIVE, "kick": bool(kick)})
    return Tuning(name, scenarios, plans, hold_plan, space, defaults, kick, record)


def run_tuning(tuning: Tuning, *, trials: int, study_path, seed: int = 0, progress=None,
               should_stop=None) -> TuneResult:
    """Run the study at `study_path` (checked: stewart.scenario.tune_study) up to `trials` finished
    trials. should_stop(): checked at every control step; when it turns True the running trial ends
    FAILED and the result holds the trials finished so far (interrupted=True)."""
    import optuna

    if trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {trials}")
    name, plans, space = tuning.name, tuning.plans, tuning.space
    study_path = Path(study_path)
    check_study_file(study_path, tuning.study_name, tuning.record)
    study = open_study(study_path, tuning.study_name, tuning.record, seed=seed, startup_trials=min(10, trials))
    complete_state = optuna.trial.TrialState.COMPLETE
    if tuning.defaults and not study.trials:
        study.enqueue_trial(tuning.defaults)

    finished: list = []  # (value, params) of the trials finished here, kept should the study file fail

    def objective(trial):
        params = {}
        for pname, (lo, hi, scale) in space.items():
            params[pname] = trial.suggest_float(pname, lo, hi, log=(scale == "log"))
        terms = objective_terms(plans, tuning.hold_plan, name, {**plans[0].controller_params(name), **params},
                                should_stop=should_stop)
        finished.append((terms["value"], params))
        for key in ("saturation", "kick_passed", "failed"):
            trial.set_user_attr(key, terms[key])
        trial.set_user_attr("worst_leg_rms_mm", terms["worst_leg_rms_mm"])
        if progress is not None:
            progress(trial.number, terms["value"])
        return terms["value"]

    def stop_between_trials(study, _trial):
        if should_stop is not None and should_stop():
            study.stop()

    interrupted = False
    missing = max(0, trials - len([t for t in study.trials if t.state == complete_state]))
    if missing:
        try:
            study.optimize(objective, n_trials=missing, callbacks=[stop_between_trials])
        except TrialStopped:
            interrupted = True
        except Exception as exc:
            reason = storage_failure(exc)  # the disk filled or the file went away: keep what ran here
            if reason is None:
                raise
            best = min(finished, key=lambda f: f[0]) if finished else None
            return TuneResult(controller=name, best_params=dict(best[1]) if best else {},
                              best_value_mm=float(best[0]) if best else None, default_value_mm=None,
                              n_trials=len(finished), study_path=study_path,
                              study_error=f"the study {study_path} could not be written: {reason}")
        interrupted = interrupted or bool(should_stop is not None and should_stop())
    done = [t for t in study.trials if t.state == complete_state]
    best = min(done, key=lambda t: t.value) if done else None
    default_value = None
    first = study.trials[0] if study.trials else None
    if first is not None and first.state == complete_state and tuning.defaults and all(
            abs(first.params.get(k, math.nan) - v) <= 1e-12 * max(1.0, abs(v)) for k, v in tuning.defaults.items()):
        default_value = float(first.value)
    return TuneResult(controller=name, best_params=dict(best.params) if best else {},
                      best_value_mm=float(best.value) if best else None, default_value_mm=default_value,
                      n_trials=len(done), study_path=study_path, interrupted=interrupted)


def tune(scenarios, name: str, *, trials: int, study_path, seed: int = 0, kick: bool = True,
         progress=None, should_stop=None) -> TuneResult:
    """Tune `name` on the training scenarios (module docstring); returns the best parameters."""
    if trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {trials}")
    Path(study_path).parent.mkdir(parents=True, exist_ok=True)
    return run_tuning(prepare_tuning(scenarios, name, kick=kick), trials=trials, study_path=study_path, seed=seed,
                      progress=progress, should_stop=should_stop)
