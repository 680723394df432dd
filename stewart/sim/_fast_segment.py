"""The compiled loop's segment: control rows [row0, row_end) of a run in one numba function.

This file is a template as well as a module: stewart.sim.fast_loop writes a copy of it per
controller kernel, with the marked import line naming that kernel (numba caches a function on
disk only when everything it calls is a global of its own module), so each controller's loop is
compiled once per machine and loaded from the cache afterwards. As written here it runs the
constant command (tests use it directly).

Per control row, in the order of the reference loop (stewart.sim.loop._reference_rows):
record the state (stewart.sim.recorder._record_row), the sensor model (stewart.sim.sensors.
sense_row; the run's noise drawn in Python beforehand, the same numbers), the controller's compiled step, the command into the recorder's
`u` (which is also the latency queue), then `substeps` times: MuJoCo's C mj_step and the
hydraulics kernel reading the joints and writing MjData.ctrl (then the shared supply's step when
the plant has one; and, when on, the mechanism forces
into MjData.qfrc_applied); then MuJoCo's fatal warning
counters. Events (payload, supply, wrench) happen in Python between segments.
"""

from __future__ import annotations

import math

from numba import carray, njit

from controllers.linear_kernels import constant_step as kernel  # KERNEL (replaced per controller)
from stewart.physics.hose_kernel import _advance_hose_from_joints
from stewart.physics.hydraulic_kernel import _SUPPLY, _advance_from_joints, _advance_supply
from stewart.physics.mechanism_forces import mechanism_forces_into
from stewart.sim.fast_mujoco import double_pointer_at, mj_step
from stewart.sim.recorder import _record_row, _record_sensors
from stewart.sim.sensors import sense_row

# Status of a segment (returned with the row reached).
DONE, NON_FINITE, BAD_COMMAND, WARNING = 0, 1, 2, 3


@njit(cache=True, nogil=True)  # the GIL released: a sink's thread writes finished rows meanwhile
def segment(row0, row_end, mj, plant, rec, ctl, sens):
    """Run rows row0 .. row_end - 1; returns (status, row): (DONE, row_end) or (DONE, n_rows) at
    the end of the run, else the failing row (NON_FINITE: state at `row` not finite, nothing of it
    kept; BAD_COMMAND: the command of `row` not finite; WARNING: after the physics of `row`)."""
    m_addr, d_addr, efc_field, n_efc, qpos, qvel, ctrl, warn, fatal, warnings_before = mj
    state, hc, x_buf, v_buf, slide_q, slide_v, aux, retracted, free_q, n_connect, i_ps, i_pt, \
        qfrc, mech, mech_on, hose, hose_c, hose_on, readout = plant
    pos, vel, spool, p1, p2, frc, pose, rqpos, rqvel, closure, supply, ret, cav, x_meas, v_meas, \
        u_rec, est_rec, sensordata, sens_rec = rec
    t, ref_len, ref_rate, ref_acc, f_ref, est_out, cargs, u_buf, p1_buf, p2_buf, u_hold, substeps, \
        lag, split, delay, n_rows = ctl
    s_cfg, s_noise, s_state, i_p1, i_p2, pos_meas, vel_meas = sens
    n_legs = state.shape[0]
    n_est = est_out.shape[0]
    supply_on = hc[_SUPPLY] != 0.0  # the shared supply, advanced after the legs' kernel
    for row in range(row0, row_end):
        tk = t[row]
        # MuJoCo's efc arrays move in its arena from step to step: read the live pointer.
        efc_pos = carray(double_pointer_at(efc_field), (n_efc,))
        if not _record_row(row, qpos, qvel, efc_pos, n_connect, state, ctrl, slide_q, slide_v,
                           retracted, free_q, pos, vel, spool, p1, p2, frc, pose, rqpos, rqvel,
                           closure, x_meas, v_meas, hc, i_ps, i_pt, aux, supply, ret, cav):
            return NON_FINITE, row
        _record_sensors(row, sensordata, sens_rec)
        # The sensors (stewart.sim.sensors.measure, operation for operation); the pressures they read
        # are the readout's: the chambers', or with hoses those at the sensing point.
        sense_row(row, s_cfg, s_noise, pos, vel, readout, i_p1, i_p2, s_state, x_meas, v_meas, p1_buf, p2_buf)
        for k in range(n_legs):
            pos_meas[row, k] = x_meas[k]
            vel_meas[row, k] = v_meas[k]
        f_row = f_ref[row] if f_ref.shape[0] > 1 else f_ref[0]  # (rows, N), or one row of zeros
        kernel(tk, ref_len[row], ref_rate[row], ref_acc[row], x_meas, v_meas, p1_buf, p2_buf, f_row, u_buf,
               est_out, cargs)
        for k in range(n_legs):
            if not math.isfinite(u_buf[k]):
                return BAD_COMMAND, row
        for k in range(n_legs):
            u_rec[row, k] = u_buf[k]
        for i in range(n_est):
            for k in range(n_legs):
                est_rec[i, row, k] = est_out[i, k]
        if row == n_rows - 1:
            return DONE, n_rows
        # Physics at the fast rate, driven by the command that has arrived (the latency).
        kq = row - lag
        for i in range(substeps):
            mj_step(m_addr, d_addr)
            if delay == 0:
                cmd = u_rec[row]
            elif i < split:
                cmd = u_rec[kq - 1] if kq >= 1 else u_hold
            else:
                cmd = u_rec[kq] if kq >= 0 else u_hold
            if hose_on:
                _advance_hose_from_joints(state, hose, qpos, qvel, slide_q, slide_v, cmd, ctrl, hc,
                                          hose_c, x_buf, v_buf)
            else:
                _advance_from_joints(state, qpos, qvel, slide_q, slide_v, cmd, ctrl, hc, x_buf, v_buf)
            if supply_on:
                _advance_supply(hc)
            if mech_on:  # explicit mechanism forces (stewart.physics.mechanism_forces)
                mechanism_forces_into(qpos, qvel, qfrc, mech)
        total = 0
        for w in fatal:
            total += warn[w]
        if total > warnings_before:
            return WARNING, row
    return DONE, row_end
