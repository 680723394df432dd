"""Preallocated time-series buffers of a run, filled one control step at a time.

One compiled call per row copies everything the report needs out of MjData and the leg state, so
recording costs ~1 us per control step instead of a dozen numpy assignments (BENCHMARKS.md). The
loop-closure error comes from MuJoCo's own constraint residuals: the first 3 * n_connect rows of
efc_pos are the connect violations (anchor on the rod end minus anchor on the platform, world
frame) of the last mj_forward, i.e. at the start of the last physics step. The supply and
return pressures at the valve ports and the cavity volume per leg (cap + rod, now) come from the hydraulics kernel's constants and option state (HydraulicLegs.constants,
HydraulicLegs.aux) in the same call. MuJoCo's `sensordata` (every sensor of the model, e.g. the
accelerometer and gyro at the cueing's reference point) is copied per row by `_record_sensors`;
like efc_pos it holds the values of the last mj_forward, at the start of the last physics step
(at row 0: of the set-up's last mj_forward).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from stewart.physics.hydraulics import CONST_RETURN_PRESSURE, CONST_SUPPLY_PRESSURE


@njit(cache=True, nogil=True)
def _record_row(row, qpos, qvel, efc_pos, n_connect, state, force, slide_q, slide_v, retracted,
                free_q, pos, vel, spool, p1, p2, frc, pose, rec_qpos, rec_qvel, closure,
                x_meas, v_meas, plant_c, i_ps, i_pt, aux, supply, ret, cav):
    """Fill row `row`; also writes the true leg lengths/velocities into x_meas/v_meas (the sensor
    model may overwrite them). Returns False when a state is non-finite."""
    ok = True
    for k in range(state.shape[0]):
        x = qpos[slide_q[k]] + retracted
        v = qvel[slide_v[k]]
        pos[row, k] = x
        vel[row, k] = v
        x_meas[k] = x
        v_meas[k] = v
        p1[row, k] = state[k, 0]
        p2[row, k] = state[k, 1]
        spool[row, k] = state[k, 2]
        frc[row, k] = force[k]
        cav[row, k] = aux[k, 1] + aux[k, 2]
        if not (math.isfinite(state[k, 0]) and math.isfinite(state[k, 1])):
            ok = False
    for i in range(qpos.shape[0]):
        rec_qpos[row, i] = qpos[i]
        if not math.isfinite(qpos[i]):
            ok = False
    for i in range(qvel.shape[0]):
        rec_qvel[row, i] = qvel[i]
        if not math.isfinite(qvel[i]):
            ok = False
    for i in range(7):
        pose[row, i] = qpos[free_q + i]
    worst = 0.0
    for c in range(min(n_connect, efc_pos.shape[0] // 3)):
        d = math.sqrt(efc_pos[3 * c] ** 2 + efc_pos[3 * c + 1] ** 2 + efc_pos[3 * c + 2] ** 2)
        worst = max(worst, d)
    closure[row] = worst
    supply[row] = plant_c[i_ps]
    ret[row] = plant_c[i_pt]
    return ok


@njit(cache=True, nogil=True)
def _record_sensors(row, sensordata, out):
    """Copy MuJoCo's sensordata into row `row` of out (rows, nsensordata)."""
    for i in range(sensordata.shape[0]):
        out[row, i] = sensordata[i]


class Recorder:
    """Buffers for n_rows control steps of a 6-leg platform run (see SimulationResult); the
    commands (`u`), the measured signals (`pos_meas`, `vel_meas`) and controller estimates are
    filled by the loop."""

    def __init__(self, n_rows: int, n_legs: int, nq: int, nv: int, n_sensordata: int = 0):
        # Uninitialised, not NaN-filled (a pass over ~100 MB for a 40 s run): both loops write every
        # row before it counts, and a failed or interrupted run keeps only those rows
        # (SimulationResult.truncated), so no unwritten element ever leaves the run.
        self.sensordata = np.empty((n_rows, n_sensordata))
        self.pos = np.empty((n_rows, n_legs))
        self.vel = np.empty((n_rows, n_legs))
        self.u = np.empty((n_rows, n_legs))
        self.spool = np.empty((n_rows, n_legs))
        self.p1 = np.empty((n_rows, n_legs))
        self.p2 = np.empty((n_rows, n_legs))
        self.force = np.empty((n_rows, n_legs))
        self.pose = np.empty((n_rows, 7))
        self.qpos = np.empty((n_rows, nq))
        self.qvel = np.empty((n_rows, nv))
        self.closure = np.empty(n_rows)
        self.supply_pressure = np.empty(n_rows)
        self.return_pressure = np.empty(n_rows)
        self.cavitation_volume = np.empty((n_rows, n_legs))
        self.estimates: dict[str, np.ndarray] = {}
        self.x_meas = np.zeros(n_legs)  # the signals the controller gets this row (stewart.sim.sensors)
        self.v_meas = np.zeros(n_legs)
        self.pos_meas = np.empty((n_rows, n_legs))  # ... recorded: measured length [m]
        self.vel_meas = np.empty((n_rows, n_legs))  # estimated velocity [m/s]
        self._n_rows = n_rows
        self._n_legs = n_legs

    def touch(self) -> None:
        """Fault in every page of the row buffers now, one write per 4 KiB (each row is written by
        the loop before it counts): a fresh process pays 0.02-0.13 s for a 40 s run's ~100 MB, which
        run_setup does on another thread while the set-up goes on (numpy writes without the GIL)."""
        for a in vars(self).values():
            if isinstance(a, np.ndarray) and a.ndim and a.shape[0] == self._n_rows and a.size:
                a.reshape(-1)[:: 4096 // a.itemsize] = 0.0

    def record(self, row, data, n_connect, state, force, slide_q, slide_v, retracted, free_q,
               legs) -> bool:
        """Row `row` from MjData and the legs (a HydraulicLegs: state, supply and return pressure,
        cavitation volume); False when something is non-finite."""
        return _record_row(
            row, data.qpos, data.qvel, data.efc_pos, n_connect, state, force, slide_q, slide_v,
            retracted, free_q, self.pos, self.vel, self.spool, self.p1, self.p2, self.force,
            self.pose, self.qpos, self.qvel, self.closure, self.x_meas, self.v_meas,
            legs.constants, CONST_SUPPLY_PRESSURE, CONST_RETURN_PRESSURE, legs.aux,
            self.supply_pressure, self.return_pressure, self.cavitation_volume,
        )

    def record_sensors(self, row: int, data) -> None:
        """Row `row` of MuJoCo's sensordata (nothing when the model has no sensors)."""
        if self.sensordata.shape[1]:
            _record_sensors(row, data.sensordata, self.sensordata)

    def record_estimates(self, row: int, estimates: dict) -> None:
        for key, value in estimates.items():
            buf = self.estimates.get(key)
            if buf is None:
                buf = self.estimates[key] = np.full((self._n_rows, self._n_legs), np.nan)
            buf[row] = value
