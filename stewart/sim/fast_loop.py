"""The compiled closed loop: many control rows per call of one numba function (issue 8 part 4).

`stewart.sim.loop.simulate(..., loop="auto")` runs this loop when the controller has a compiled
step (controllers.base.CompiledStep: `Controller.compiled_step()` returns one) and MuJoCo's C
library and the mjData layout it needs are found; otherwise the readable Python loop of
stewart.sim.loop (`loop="reference"`), which computes the same series (tests/test_fast_loop.py).

What runs where:
- compiled (stewart/sim/_fast_segment.py, one function per controller kernel): per control row
  the recorder row, the sensor model, the controller's kernel, the command queue of the latency;
  per physics step MuJoCo's C `mj_step` (stewart.sim.fast_mujoco) and the hydraulics kernel;
  after each control period MuJoCo's fatal warning counters (read in place in mjData).
- Python, between segments: the events (payload changes, supply-pressure changes, wrench start
  and end; `run_setup._apply_events`, the same code as the reference loop, called at every row where
  one of them can change anything: the change rows, and every row of a supply ramp), progress
  and should_stop. A segment ends at the next such row, and, when progress or should_stop is
  given, after every row k with k % max(1, rows // 100) == 0: progress is reported at the same
  rows as the reference loop, should_stop is checked at every event row and every
  max(1, rows // 100) rows (the reference loop checks it every row).
- Failures come back as a status and the row reached (non-finite state, non-finite command,
  MuJoCo warning) and become the reference loop's messages and partial results.
- Sensor noise: drawn in Python before either loop starts (stewart.sim.sensors.draw_noise, on
  run_setup._Background's thread during the set-up, waited for before the first row), so both
  loops scale the same numbers; the sensor step is
  stewart.sim.sensors.sense_row, the compiled twin of the reference loop's sensors.measure.

Each controller kernel gets its own copy of the segment module (generated from
_fast_segment.py into a cache folder, `cache_dir()`), so numba caches each compiled loop on disk;
the copy is named by a digest of the sources it compiles in, so a change in one of them (or
another checkout sharing the folder) gets its own copy and compilation.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import pathlib
import sys
import warnings
from dataclasses import dataclass

import mujoco
import numpy as np

from stewart.sim import _fast_segment
from stewart.sim import fast_mujoco as fm
from stewart.sim.cold_start import choose_compiled
from stewart.sim.compile_cache import cache_dir
from stewart.sim.run_setup import (
    _FATAL_WARNINGS,
    _apply_events,
    _bad_command_message,
    _interrupted_message,
    _non_finite_message,
    _warning_message,
)

_TEMPLATE_IMPORT = "from controllers.linear_kernels import constant_step as kernel  # KERNEL"
_EVENT_TOL = 1e-12  # run_setup._apply_events: a payload change applies at t_k >= time - 1e-12


@dataclass
class Fast:
    """What `run_rows` needs besides the _Run: the compiled segment and its argument tuples."""

    segment: object
    mj: tuple
    plant: tuple
    rec: tuple
    ctl: tuple
    sens: tuple  # the sensor model's constants, noise, state, pressure columns, measured series
    step: object  # the CompiledStep
    u_buf: np.ndarray


_SEGMENTS: dict[tuple[str, str], object] = {}


def _digest(kernel) -> str:
    """Digest of every source the compiled segment of `kernel` compiles in."""
    import stewart.physics.hydraulic_kernel as hk
    import stewart.sim.recorder as recorder
    import stewart.sim.sensors as sensors

    here = pathlib.Path(hk.__file__).parent
    files = [pathlib.Path(_fast_segment.__file__), pathlib.Path(fm.__file__),
             pathlib.Path(recorder.__file__), pathlib.Path(sensors.__file__), pathlib.Path(hk.__file__),
             *(here / f"{n}.py" for n in ("valve", "oil", "supply", "mechanism_forces", "hose_kernel"))]
    kernel_file = inspect.getsourcefile(kernel.py_func)
    files.append(pathlib.Path(kernel_file))
    module = sys.modules.get(kernel.py_func.__module__)
    for value in vars(module).values() if module is not None else ():
        sub = getattr(value, "__file__", None)  # kernel modules it imports (e.g. afsmc_kernel)
        if sub and sub.endswith(".py") and "controllers" in pathlib.Path(sub).parts:
            files.append(pathlib.Path(sub))
    h = hashlib.sha256()
    for f in sorted(set(files)):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def segment_for(kernel):
    """The compiled segment function whose controller step is `kernel` (a numba dispatcher)."""
    module_name, name = kernel.py_func.__module__, kernel.py_func.__name__
    key = (module_name, name)
    if key in _SEGMENTS:
        return _SEGMENTS[key]
    source = pathlib.Path(_fast_segment.__file__).read_text()
    if _TEMPLATE_IMPORT not in source:
        raise RuntimeError("stewart/sim/_fast_segment.py lost its KERNEL import line")
    digest = _digest(kernel)
    source = source.replace(_TEMPLATE_IMPORT, f"from {module_name} import {name} as kernel  # KERNEL")
    source = f"# generated by stewart.sim.fast_loop from _fast_segment.py; sources {digest}\n" + source
    # The digest is in the name: checkouts or versions with other sources never share a file.
    stem = f"segment_{module_name.replace('.', '_')}_{name}_{digest}"
    path = cache_dir() / f"{stem}.py"
    if not path.is_file() or path.read_text() != source:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(source)
        os.replace(tmp, path)
    mod_name = f"stewart_fast_loop_{stem}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # numba's cache finds the function's globals by module name
    spec.loader.exec_module(module)
    _SEGMENTS[key] = module.segment
    return module.segment


def _defining_class(cls, attr):
    for klass in cls.__mro__:
        if attr in vars(klass):
            return klass
    return None


def prepare(r):
    """(Fast, None) when this run can use the compiled loop, else (None, the reason)."""
    controller = r.controller
    cls = type(controller)
    getter = getattr(controller, "compiled_step", None)
    if not callable(getter):
        return None, f"controller {controller.name!r} has no compiled_step()"
    # A subclass that overrides compute but inherits compiled_step would run its parent's law.
    owner = _defining_class(cls, "compiled_step")
    law = _defining_class(cls, "compute")
    if law not in (None, owner) and issubclass(law, owner):
        return None, f"{cls.__name__}.compute overrides the law its compiled_step() compiles"
    step = getter()
    if step is None:
        return None, f"controller {controller.name!r} has no compiled step"
    wants_forces = bool(getattr(controller, "uses_reference_forces", False))
    if wants_forces and r.refs.force is None:
        return None, f"controller {controller.name!r} needs the reference leg forces"
    if fm.LIBRARY is None:
        return None, "MuJoCo's shared library was not found in the mujoco package"
    model, data = r.model, r.data
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EQUALITY or not np.all(model.eq_active0):
        return None, "the recorder's closure error needs every equality constraint active"
    efc_field = fm.efc_pos_field(model, data)
    if efc_field is None:
        return None, "the mjData layout (efc_pos) was not recognised"
    n_efc = 3 * r.n_connect
    est = np.ascontiguousarray(step.est_out, dtype=float)
    if est is not step.est_out or est.shape != (len(step.estimate_names), 6):
        return None, f"controller {controller.name!r}: est_out must be float64 ({len(step.estimate_names)}, 6)"
    rec, legs = r.rec, r.legs
    n_est = len(step.estimate_names)
    est_rec = np.empty((max(n_est, 1), r.n_rows, 6))  # every complete row written (Recorder: no NaN fill)
    for i, name in enumerate(step.estimate_names):
        rec.estimates[name] = est_rec[i]
    u_buf = np.zeros(6)
    warn = data.warning.number
    fatal = np.array([int(w) for w in _FATAL_WARNINGS], dtype=np.int64)
    from stewart.physics.hydraulics import CONST_RETURN_PRESSURE, CONST_SUPPLY_PRESSURE

    refs = r.refs
    mj = (model._address, data._address, efc_field, n_efc, data.qpos, data.qvel, data.ctrl, warn,
          fatal, int(r.warnings_before))
    mech = r.mechanism
    plant = (legs.state, legs.constants, legs._x_buf, legs._v_buf, r.slide_q, r.slide_v, legs.aux,
             float(r.retracted), int(r.free_q), int(r.n_connect), CONST_SUPPLY_PRESSURE,
             CONST_RETURN_PRESSURE, data.qfrc_applied, np.zeros(1) if mech is None else mech,
             mech is not None, *_hose_arrays(legs))
    recs = (rec.pos, rec.vel, rec.spool, rec.p1, rec.p2, rec.force, rec.pose, rec.qpos, rec.qvel,
            rec.closure, rec.supply_pressure, rec.return_pressure, rec.cavitation_volume,
            rec.x_meas, rec.v_meas, rec.u, est_rec, data.sensordata, rec.sensordata)
    # The reference leg forces per row for a controller that declares them, else one row of zeros.
    f_ref = _c(refs.force) if wants_forces else np.zeros((1, 6))
    ctl = (refs.t, _c(refs.length), _c(refs.rate), _c(refs.acceleration), f_ref, step.est_out,
           tuple(step.args), u_buf, np.zeros(6), np.zeros(6), r.u_hold, int(r.substeps),
           int(r.lag), int(r.split), int(r.delay), int(r.n_rows))
    i_p1, i_p2 = r.pressure_columns
    sens = (r.sensor_cfg, _c(r.sensor_noise), r.sensor_state, int(i_p1), int(i_p2), rec.pos_meas, rec.vel_meas)
    try:  # compile (first use on this machine) or load from the cache, running no row
        segment = segment_for(step.kernel)
        args = (0, 0, mj, plant, recs, ctl, sens)
        if not choose_compiled(segment, args, r, forced=r.loop != "auto"):
            rec.estimates.clear()
            return None, "its compiled loop is not in numba's cache yet (stewart.sim.cold_start)"
        segment(*args)
    except Exception as exc:  # e.g. a user's kernel that does not compile with the loop
        rec.estimates.clear()
        if r.loop == "auto":
            warnings.warn(f"stewart: no compiled loop for controller {controller.name!r} "
                          f"({type(exc).__name__}: {exc}); running the reference loop", stacklevel=4)
        return None, f"its compiled segment failed ({type(exc).__name__}: {exc})"
    return Fast(segment, mj, plant, recs, ctl, sens, step, u_buf), None


def _c(a):
    return np.ascontiguousarray(a, dtype=float)


def _hose_arrays(legs):
    """(hose state, hose constants, on, pressure readout) for the segment (placeholders without)."""
    from stewart.sim.plant_effects import pressure_readout

    hose = getattr(legs, "hose_state", None)
    if hose is None:
        return np.zeros((1, 4)), np.zeros(4), False, pressure_readout(legs)
    return hose, legs.hose_constants, True, pressure_readout(legs)


def event_rows(r) -> np.ndarray:
    """Rows at which run_setup._apply_events can change something (row 0 always): payload change
    rows, wrench start and end rows, supply change rows and every row of a supply ramp."""
    t = r.t
    rows = [0]
    for p in r.payload_changes:
        hit = np.flatnonzero(t + _EVENT_TOL >= p.time_s)
        if hit.size:
            rows.append(int(hit[0]))
    if r.has_wrenches:
        for w in r.disturbances.wrenches:
            rows.append(int(np.searchsorted(t, w.start_s, side="left")))
            end = w.start_s + w.duration_s
            if np.isfinite(end):
                rows.append(int(np.searchsorted(t, end, side="left")))
    if r.has_supply_changes:
        for c in r.disturbances.supply_changes:
            k0 = int(np.searchsorted(t, c.time_s, side="left"))
            rows.append(k0)
            if c.ramp_s > 0:
                k1 = int(np.searchsorted(t, c.time_s + c.ramp_s, side="left"))
                rows.extend(range(k0, k1 + 1))
    rows = np.unique(np.asarray(rows, dtype=np.int64))
    return rows[rows < r.n_rows]


def run_rows(r, fast: Fast, progress, should_stop, series_sink=None):
    """The compiled loop; returns (complete_rows, error, interrupted) like loop._reference_rows.
    series_sink.rows_done(stop) after each segment (loop.simulate); the segment releases the GIL,
    so the sink's thread writes the finished rows meanwhile."""
    n_rows, t = r.n_rows, r.t
    events = event_rows(r)
    is_event = np.zeros(n_rows + 1, dtype=bool)
    is_event[events] = True
    stops = np.zeros(n_rows + 1, dtype=bool)
    stops[events] = True
    if progress is not None or should_stop is not None or series_sink is not None:
        stops[np.arange(0, n_rows, r.report_every) + 1] = True
    stops[n_rows] = True
    stop_rows = np.flatnonzero(stops)
    sens = fast.sens
    segment = fast.segment
    mj, plant, rec, ctl = fast.mj, fast.plant, fast.rec, fast.ctl
    complete, error, interrupted = 0, None, None
    row = 0
    j = 0
    while row < n_rows:
        tk = t[row]
        if should_stop is not None and stops[row] and should_stop():
            interrupted = _interrupted_message(tk)
            break
        if is_event[row]:
            _apply_events(r, tk)
        while stop_rows[j] <= row:
            j += 1
        end = int(stop_rows[j])
        status, reached = segment(row, end, mj, plant, rec, ctl, sens)
        if status == _fast_segment.NON_FINITE:
            complete, error = reached, _non_finite_message(t[reached])
            break
        if status == _fast_segment.BAD_COMMAND:
            complete, error = reached, _bad_command_message(r.controller, fast.u_buf.copy(), t[reached])
            break
        if status == _fast_segment.WARNING:
            complete, error = reached + 1, _warning_message(r, t[reached + 1])
            break
        complete = reached
        if series_sink is not None:
            series_sink.rows_done(reached)
        if progress is not None:
            for k in range(row, min(end, n_rows - 1)):
                if k % r.report_every == 0:
                    progress(k, n_rows)
        row = end
    return complete, error, interrupted
