"""MPC cueing: a quadratic programme per cueing period (OSQP) that trades the felt cue against the
platform's workspace and leg limits.

Model (linear, time-invariant): eight double integrators with the acceleration as input, the
surge, sway, heave translation (x, y, z, home axes), the tilt (roll_t, pitch_t) and the rotational
cue (roll_r, pitch_r, yaw); the platform's pose is (x, y, z, roll_t + roll_r, pitch_t + pitch_r,
yaw). The cue felt at the reference point r (small angles, stewart.cueing.cues linearised):

    f = a + alpha x r - g (pitch, -roll, 0),   perceived rate = (roll_r', pitch_r', yaw'),

the tilt's rate being held under the canals' threshold by a constraint, as in the classical
washout's tilt coordination. A second constraint keeps every total roll, pitch and yaw rate
(tilt and rotational cue) within +-`rate_cue_bound_deg_s` unless the vehicle turns that way faster
than the bound (then the rate may exceed it in the vehicle's direction only): without it the
cheapest cue is a fast rotation that lets gravity supply the specific force, a false rotational
cue. A third, soft (slack variables), keeps the total roll and pitch within `total_tilt_limit_deg`:
without it the rotational cue adds to the tilt beyond the tilt limit, a heave cue g (1 - cos) the
linear cue model does not see. With `reference_preview` the vehicle's future cue, averaged over
each interval, replaces the prediction below (`run` takes it from the input series). The horizon of `horizon_s` is split into `blocks` intervals, the
first one cueing period long, the others growing geometrically (move blocking: one acceleration
per interval), and the vehicle's cue is predicted without preview as a persistent part, the cue low-passed
(first order) over `reference_persistence_s`, plus the rest decaying exponentially with
`reference_decay_s`: a cue assumed to last the whole horizon makes every translational onset cue
look costly (the platform must brake against it later), one assumed to vanish makes the slow
tilt of a sustained cue look useless.

Cost, each term per interval times its length: the cue errors scaled by the perception thresholds
(an error of one threshold costs 1), the translation, its velocity and the rotational cue's angle
scaled by `position_scale_m`, `velocity_scale_m_s`, `rotation_scale_rad` (the washout to
neutral), the accelerations by `acceleration_scale_m_s2`, and their change between intervals
(the first against the last applied acceleration) by `jerk_scale_m_s3`. Constraints at every interval's end:
every leg inside its stroke less a margin (the leg lengths linearised at home, J q, plus the
linearisation's error l(q) - l_0 - J q evaluated exactly along the previous step's plan: only the
bounds change, so the QP's matrices and OSQP's factorisation stay fixed), every universal joint's
hinges and spherical joint's cone (an inscribed octagon) inside the mechanical limits less
`joint_margin_deg`, treated the same way at JOINT_INTERVALS intervals (they are 36 dense rows
each; the exact lengths and joints along the plan come from a compiled kernel,
stewart.cueing.workspace_kernel), every leg's speed under `leg_speed_fraction` of the valve's no-load speed, the tilt's
angle (from the first interval ending after a tilt at its rate limit can stop, widened by that
stopping distance; the applied tilt brakes before the exact limit), rate and acceleration limits,
and bounds on the accelerations. The tilt acceleration that
is applied is clipped once more as in the classical tracker, so the applied tilt never exceeds
its rate or acceleration limit whatever the solver's tolerance. If OSQP returns no solution the
step applies the last plan's next input, and from the second failure in a row brakes every axis
to rest at its acceleration bound (replaying the shifted plan repeats its last input: measured, a
platform commanded 15 strokes away on a random manoeuvre with `reference_decay_s = 1000`); counted
(`stats()["fallback_steps"]`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import sparse

from stewart.core.errors import ConfigError
from stewart.cueing.mpc_params import MPC_PARAMS
from stewart.cueing.params import parse
from stewart.cueing.perception import SPECIFIC_FORCE_THRESHOLD_M_S2
from stewart.cueing.vehicle import GRAVITY_M_S2

N_DOF = 8  # x, y, z, roll_t, pitch_t, roll_r, pitch_r, yaw
EPS = 1e-3  # OSQP tolerances (absolute and relative)
MAX_ITER = 100  # OSQP iterations per step; an unfinished iterate is used (counted) and the tilt clipped
JOINT_INTERVALS = 3  # intervals (spread over the horizon) at which the joint limits are constrained
_TILT = (3, 4)
_ROT = (5, 6, 7)
_POSE = np.zeros((6, N_DOF))
_POSE[0, 0] = _POSE[1, 1] = _POSE[2, 2] = 1.0
_POSE[3, 3] = _POSE[3, 5] = _POSE[4, 4] = _POSE[4, 6] = _POSE[5, 7] = 1.0
__all__ = ["MPC_PARAMS", "MpcCueing"]


def _blocks(period: float, horizon: float, n: int) -> np.ndarray:
    """Interval lengths [s]: the first one cueing period, then growing by a common ratio to the horizon."""
    if n * period >= horizon:
        return np.full(n, period)
    lo, hi = 1.0, 10.0
    for _ in range(200):  # sum of period * rho^j, j < n, equal to the horizon
        mid = 0.5 * (lo + hi)
        total = period * (mid**n - 1.0) / (mid - 1.0)
        lo, hi = (mid, hi) if total < horizon else (lo, mid)
    return period * lo ** np.arange(n)


class MpcCueing:
    """The MPC cueing as a stepped algorithm: `step(f, omega) -> (q, qd, qdd)` like
    ClassicalWashout; limits: a stewart.cueing.workspace.PlatformLimits (stroke margin
    re-applied from the parameters); reference_point_m (3,) [m] in the platform frame."""

    def __init__(self, params: Mapping[str, Any], period_s: float, *, limits, reference_point_m=(0.0, 0.0, 0.0),
                 gravity_m_s2: float = GRAVITY_M_S2):
        import osqp

        self.params = dict(params)
        p = self.params
        if float(p["blocks"]) != int(p["blocks"]):
            raise ConfigError(f"blocks = {p['blocks']!r}; give an integer", key="blocks")
        self.h = float(period_s)
        self.g = float(gravity_m_s2)
        self.r = np.asarray(reference_point_m, dtype=float)
        self.tau = _blocks(self.h, float(p["horizon_s"]), int(p["blocks"]))
        self.rate_limit = math.radians(p["tilt_rate_limit_deg_s"])
        self.acc_limit = math.radians(p["tilt_acceleration_limit_deg_s2"])
        self.tilt_limit = math.radians(p["tilt_limit_deg"])
        self.k_f = np.asarray(p["specific_force_scale"])
        self._build(limits)
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, np.zeros(self._nu + self._ns), self._A, self._lo0, self._hi0, verbose=False,
                           warm_starting=True, polishing=False, eps_abs=EPS, eps_rel=EPS, max_iter=MAX_ITER,
                           adaptive_rho=True, check_termination=10)
        self.reset()

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], period_s: float, *, limits, reference_point_m=(0.0, 0.0, 0.0),
                  gravity_m_s2: float = GRAVITY_M_S2):
        return cls(parse(MPC_PARAMS, table, "cueing (mpc)"), period_s, limits=limits,
                   reference_point_m=reference_point_m, gravity_m_s2=gravity_m_s2)

    # ------------------------------------------------------------------ the QP's matrices
    def _build(self, limits) -> None:
        p, g, r, tau = self.params, self.g, self.r, self.tau
        n = tau.size
        ends = np.cumsum(tau)
        # pos_{j+1} = pos0 + vel0 T_{j+1} + sum_i<=j Mp[j, i] u_i ; vel_{j+1} = vel0 + sum Mv[j, i] u_i
        mp = np.zeros((n, n))
        mv = np.zeros((n, n))
        for j in range(n):
            for i in range(j + 1):
                mv[j, i] = tau[i]
                mp[j, i] = 0.5 * tau[i] ** 2 + tau[i] * (ends[j] - ends[i])
        eye = np.eye(N_DOF)
        self._nu = nu = n * N_DOF
        pos_u = np.kron(mp, eye)  # (n*8, nu): predicted positions from the inputs
        vel_u = np.kron(mv, eye)
        pos_x = np.kron(ends[:, None], eye)  # from vel0
        one = np.kron(np.ones((n, 1)), eye)  # from pos0 / vel0
        x0_pos = np.hstack([one, pos_x])  # predicted positions from the state (pos0, vel0)
        x0_vel = np.hstack([np.zeros_like(one), one])
        u_id = np.eye(nu)
        # Felt cue rows per interval: f = Fa u + Fp pos; perceived rate = Wv vel.
        fa = np.zeros((3, N_DOF))
        fa[0, 0] = fa[1, 1] = fa[2, 2] = 1.0
        for t_dof, r_dof, axis in ((3, 5, 0), (4, 6, 1)):
            alpha = np.zeros(3)
            alpha[axis] = 1.0
            lever = np.cross(alpha, r)
            fa[:, t_dof] += lever
            fa[:, r_dof] += lever
        fa[:, 7] += np.cross([0.0, 0.0, 1.0], r)
        fp = np.zeros((3, N_DOF))
        fp[0, 4] = fp[0, 6] = -g
        fp[1, 3] = fp[1, 5] = g
        wv = np.zeros((3, N_DOF))
        wv[0, 5] = wv[1, 6] = wv[2, 7] = 1.0
        blk = lambda m: np.kron(np.eye(n), m)  # noqa: E731
        rows, cx, cr, weights = [], [], [], []
        decay = np.exp(-(ends - 0.5 * tau) / float(p["reference_decay_s"]))[:, None]  # at each interval's middle
        keep = np.ones((n, 1))
        # ref = (transient f, transient omega, persistent f, persistent omega), 12 columns
        ref_f = np.hstack([np.kron(decay, np.hstack([np.eye(3), np.zeros((3, 3))])),
                           np.kron(keep, np.hstack([np.eye(3), np.zeros((3, 3))]))])
        ref_w = np.hstack([np.kron(decay, np.hstack([np.zeros((3, 3)), np.eye(3)])),
                           np.kron(keep, np.hstack([np.zeros((3, 3)), np.eye(3)]))])
        sw = np.repeat(tau, 3)  # interval lengths per row of a 3-vector term
        terms = [
            (blk(fa) @ u_id + blk(fp) @ pos_u, blk(fp) @ x0_pos, -ref_f, p["specific_force_error_m_s2"]),
            (blk(wv) @ vel_u, blk(wv) @ x0_vel, -ref_w, p["angular_rate_error_rad_s"]),
            (blk(eye[:3]) @ pos_u, blk(eye[:3]) @ x0_pos, None, p["position_scale_m"]),
            (blk(eye[:3]) @ vel_u, blk(eye[:3]) @ x0_vel, None, p["velocity_scale_m_s"]),
            (blk(eye[5:8]) @ pos_u, blk(eye[5:8]) @ x0_pos, None, p["rotation_scale_rad"]),
        ]
        for e_u, e_x, e_r, scale in terms:
            rows.append(e_u)
            cx.append(e_x)
            cr.append(np.zeros((e_u.shape[0], 12)) if e_r is None else e_r)
            weights.append(sw / np.tile(np.asarray(scale, dtype=float) ** 2, n))
        e_u = np.vstack(rows)
        wgt = np.concatenate(weights)
        reg = np.repeat(tau, N_DOF) / float(p["acceleration_scale_m_s2"]) ** 2
        # Jerk: (u_j - u_{j-1}) / tau_j over the jerk scale, u_{-1} the last applied acceleration.
        diff = np.eye(n) - np.eye(n, k=-1)
        jw = np.repeat(1.0 / tau, N_DOF) / float(p["jerk_scale_m_s3"]) ** 2  # tau (du / tau)^2 = du^2 / tau
        d_u = np.kron(diff, eye)
        first = np.zeros((nu, N_DOF))
        first[:N_DOF] = -eye  # the residual of interval 0 is u_0 - u_prev
        p_jerk = d_u.T @ (jw[:, None] * d_u)
        self._q_prev = d_u.T @ (jw[:, None] * first)  # linear term from u_prev
        self._qx = e_u.T @ (wgt[:, None] * np.vstack(cx))  # linear term = qx @ x0 + qr @ ref
        self._qr = e_u.T @ (wgt[:, None] * np.vstack(cr))
        # With preview: the vehicle's cue (f - f_rest, omega) averaged over each interval, (n * 6).
        pick_f = np.kron(np.eye(n), np.hstack([np.eye(3), np.zeros((3, 3))]))
        pick_w = np.kron(np.eye(n), np.hstack([np.zeros((3, 3)), np.eye(3)]))
        c_prev = np.vstack([-pick_f, -pick_w, np.zeros((e_u.shape[0] - 6 * n, 6 * n))])
        self._qr_preview = e_u.T @ (wgt[:, None] * c_prev)
        edges = np.concatenate([[0.0], ends]) / self.h
        self._preview_edges = np.maximum(np.round(edges).astype(np.int64), np.arange(n + 1))  # >= 1 sample each
        # Constraints: legs (stroke, speed), tilt angle and rate, input bounds.
        jac = np.asarray(limits.jacobian) @ _POSE
        margin = float(p["stroke_margin_m"])
        lo_len = limits.retracted_length_m + margin - limits.home_lengths_m
        hi_len = limits.retracted_length_m + limits.stroke_m - margin - limits.home_lengths_m
        if np.any(lo_len >= 0) or np.any(hi_len <= 0):
            raise ConfigError("stroke_margin_m leaves the home pose outside the stroke; give a smaller one",
                              key="stroke_margin_m")
        v_max = float(p["leg_speed_fraction"]) * limits.max_speed_m_s
        tilt_sel = eye[list(_TILT)]
        rate_sel = _POSE[3:6]  # total roll, pitch, yaw rate
        u_bound = np.array([p["acceleration_limit_m_s2"]] * 3 + [self.acc_limit] * 2
                           + [p["angular_acceleration_limit_rad_s2"]] * 3)
        self._u_bound = u_bound
        self._cue_bound = np.radians(np.asarray(p["rate_cue_bound_deg_s"], dtype=float))
        # The tilt angle's rows start at the first interval ending after a tilt at its rate limit
        # can stop, and allow the stopping distance beyond the limit: a tilt at the rate limit close
        # to the angle limit could otherwise not satisfy them (infeasible QP). The applied tilt then
        # brakes before the exact limit (`step`).
        stop_s = self.rate_limit / self.acc_limit
        late = np.flatnonzero(ends >= stop_s) if np.any(ends >= stop_s) else np.array([n - 1])
        tilt_lim_qp = self.tilt_limit + self.rate_limit**2 / (2.0 * self.acc_limit)
        late_sel = np.kron(np.eye(n)[late], tilt_sel)
        nl = 2 * late.size
        # The total roll and pitch (tilt + rotational cue) under total_tilt_limit_deg, softly: one
        # slack >= 0 per row (a vehicle rotation can carry the total beyond it faster than the
        # rate bounds can bring it back, which as a hard row would make the QP infeasible).
        ns = nl
        zero = lambda rows: np.zeros((rows, ns))  # noqa: E731
        total_lim = math.radians(p["total_tilt_limit_deg"])
        total_sel = np.kron(np.eye(n)[late], _POSE[3:5])
        slack = np.eye(ns)
        # An excess e [rad] lowers f_z by about g sin(limit) e: weighted 1e4 x a heave cue error (a hard
        # bound in effect while it can be kept).
        w_slack = 1e4 * np.repeat(tau[late], 2) * (g * math.sin(total_lim)
                                                   / SPECIFIC_FORCE_THRESHOLD_M_S2[2]) ** 2
        # Joint coordinates (stewart.cueing.workspace), linearised at home by central differences.
        self._joint_blocks = np.unique(np.round(np.linspace(1, n - 1, JOINT_INTERVALS)).astype(np.int64))
        jc = np.zeros((36, 6))
        if limits.top_axes is not None:
            for i in range(6):
                dq = np.zeros((2, 6))
                dq[0, i], dq[1, i] = 1e-6, -1e-6
                c = limits.joint_coordinates(dq)
                jc[:, i] = (c[0] - c[1]) / 2e-6
        self._jc = jc
        self._tangents = np.ascontiguousarray(limits._tangents()) if limits.top_axes is not None else None
        jsel = np.kron(np.eye(n)[self._joint_blocks], jc @ _POSE)
        nj = jsel.shape[0]
        jb = np.tile(limits.joint_bounds(math.radians(p["joint_margin_deg"])), self._joint_blocks.size) \
            if limits.top_axes is not None else np.full(nj, np.inf)
        fam = [  # (rows over U, rows over the slacks, rows over x0, lower, upper)
            (blk(jac) @ pos_u, zero(6 * n), blk(jac) @ x0_pos, np.tile(lo_len, n), np.tile(hi_len, n)),
            (jsel @ pos_u, zero(nj), jsel @ x0_pos, -jb, jb),
            (blk(jac) @ vel_u, zero(6 * n), blk(jac) @ x0_vel, np.full(6 * n, -v_max), np.full(6 * n, v_max)),
            (late_sel @ pos_u, zero(nl), late_sel @ x0_pos, np.full(nl, -tilt_lim_qp), np.full(nl, tilt_lim_qp)),
            (blk(tilt_sel) @ vel_u, zero(2 * n), blk(tilt_sel) @ x0_vel, np.full(2 * n, -self.rate_limit),
             np.full(2 * n, self.rate_limit)),
            (blk(rate_sel) @ vel_u, zero(3 * n), blk(rate_sel) @ x0_vel, np.zeros(3 * n), np.zeros(3 * n)),
            (u_id, zero(nu), np.zeros((nu, 2 * N_DOF)), np.tile(-u_bound, n), np.tile(u_bound, n)),
            (total_sel @ pos_u, -slack, total_sel @ x0_pos, np.full(ns, -np.inf), np.full(ns, total_lim)),
            (total_sel @ pos_u, slack, total_sel @ x0_pos, np.full(ns, -total_lim), np.full(ns, np.inf)),
            (np.zeros((ns, nu)), slack, np.zeros((ns, 2 * N_DOF)), np.zeros(ns), np.full(ns, np.inf)),
        ]
        sizes = [f[0].shape[0] for f in fam]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        self._leg_rows = slice(0, sizes[0])
        self._joint_rows = slice(int(offsets[1]), int(offsets[2]))
        self._rate_rows = slice(int(offsets[5]), int(offsets[6]))
        self._A = sparse.csc_matrix(np.vstack([np.hstack([f[0], f[1]]) for f in fam]))
        self._ax = np.vstack([f[2] for f in fam])
        self._lo0 = np.concatenate([f[3] for f in fam])
        self._hi0 = np.concatenate([f[4] for f in fam])
        self._ns = ns
        self._slack_cost = np.zeros(ns)
        p_u = e_u.T @ (wgt[:, None] * e_u) + np.diag(reg) + p_jerk
        self._P = sparse.csc_matrix(np.triu(np.block([[p_u, np.zeros((nu, ns))], [np.zeros((ns, nu)), np.diag(w_slack)]])))
        self._limits = limits
        self._jac_t = np.ascontiguousarray(np.asarray(limits.jacobian).T)
        self._pos_u, self._x0_pos = pos_u, x0_pos
        self._leg_margin = (lo_len, hi_len, v_max)

    def _exact(self, pose: np.ndarray):
        """(leg lengths (n, 6), joint coordinates at the joint intervals (3, 36)) along a plan."""
        from stewart.cueing.workspace_kernel import lengths_and_joints

        lim = self._limits
        lengths = np.empty((pose.shape[0], 6))
        joints = np.empty((self._joint_blocks.size, 36))
        lengths_and_joints(pose, self._joint_blocks, lim.home_position_m, lim.base_points_m, lim.top_points_m,
                           lim.barrel_rotations, self._tangents, lengths, joints)
        return lengths, joints

    # ------------------------------------------------------------------ stepping
    def reset(self) -> None:
        self.pos = np.zeros(N_DOF)
        self.vel = np.zeros(N_DOF)
        self._plan = np.zeros(self._nu)  # the last solution (inputs per interval)
        self._u_prev = np.zeros(N_DOF)  # the last applied accelerations
        self._slow = np.zeros(6)  # the low-passed cue (f - f_rest, omega), predicted to persist
        self._fallbacks = 0
        self._failed_in_row = 0
        self._unfinished = 0
        self._solve_s = []
        self._iters = []

    def _cue(self, f, omega) -> np.ndarray:
        """The cue the MPC tracks, (..., 6): the scaled f - f_rest [m/s^2] and omega [rad/s]."""
        return np.concatenate([self.k_f * (np.asarray(f, dtype=float) - (0.0, 0.0, self.g)),
                               np.asarray(omega, dtype=float)], axis=-1)

    def step(self, f, omega, preview=None):
        """Offsets (6,), rates, accelerations at the step's start for the vehicle's f (3,) [m/s^2]
        and omega (3,) [rad/s]; advances one period. preview: the cue (`_cue`) averaged over each
        interval of the horizon (blocks, 6), the future known (reference_preview = 1); None: the
        future predicted from the past (module docstring)."""
        cue = self._cue(f, omega)
        self._slow += (cue - self._slow) * (1.0 - math.exp(-self.h / float(self.params["reference_persistence_s"])))
        ref = np.concatenate([cue - self._slow, self._slow])
        x0 = np.concatenate([self.pos, self.vel])
        start = time.perf_counter()
        lo, hi = self._lo0.copy(), self._hi0.copy()
        w_ref, bound = cue[3:], self._cue_bound
        big = 10.0  # [rad/s] no bound in the vehicle's direction when it turns faster than the bound
        lo[self._rate_rows] = np.tile(np.where(w_ref <= -bound, -big, -bound), self.tau.size)
        hi[self._rate_rows] = np.tile(np.where(w_ref >= bound, big, bound), self.tau.size)
        # A rate the vehicle's cue has just stopped backing cannot vanish at once: the first
        # interval's bound reaches to what half the angular-acceleration limit can remove in it.
        now = _POSE[3:6] @ self.vel
        reach = 0.5 * float(self.params["angular_acceleration_limit_rad_s2"]) * self.tau[0]
        first = slice(self._rate_rows.start, self._rate_rows.start + 3)
        lo[first] = np.minimum(lo[first], now + reach)
        hi[first] = np.maximum(hi[first], now - reach)
        if self._limits.top_axes is not None:  # the exact leg lengths and joints along the last plan
            pose = np.ascontiguousarray((self._pos_u @ self._plan + self._x0_pos @ x0).reshape(-1, N_DOF) @ _POSE.T)
            lengths, joints = self._exact(pose)
            err = (lengths - self._limits.home_lengths_m - pose @ self._jac_t).ravel()
            lo[self._leg_rows] -= err
            hi[self._leg_rows] -= err
            jerr = (joints - pose[self._joint_blocks] @ self._jc.T).ravel()
            lo[self._joint_rows] -= jerr
            hi[self._joint_rows] -= jerr
        ax0 = self._ax @ x0
        lin = self._qr @ ref if preview is None else self._qr_preview @ np.asarray(preview, dtype=float).ravel()
        q = np.concatenate([self._qx @ x0 + lin + self._q_prev @ self._u_prev, self._slack_cost])
        self._solver.update(q=q, l=lo - ax0, u=hi - ax0)
        res = self._solver.solve(raise_error=False)
        iters = int(res.info.iter)
        if res.info.status_val not in (1, 2, -2):  # a second try from where the first one stopped
            res = self._solver.solve(raise_error=False)
            iters += int(res.info.iter)
        self._solve_s.append(time.perf_counter() - start)
        self._iters.append(iters)
        if res.info.status_val in (1, 2, -2) and res.x is not None and np.all(np.isfinite(res.x)):
            self._unfinished += int(res.info.status_val == -2)
            self._failed_in_row = 0
            u = np.array(res.x[:N_DOF])
            plan = res.x[:self._nu]
            self._plan = np.concatenate([plan[N_DOF:], plan[-N_DOF:]])  # shifted by one interval
        else:  # no solution: the last plan's next input (then clipped below), counted
            self._fallbacks += 1
            self._failed_in_row += 1
            u = np.array(self._plan[:N_DOF])
            if self._failed_in_row > 1:  # the shifted plan repeats its last input: brake to rest instead
                u = np.clip(-self.vel / self.h, -self._u_bound, self._u_bound)
            self._plan = np.concatenate([self._plan[N_DOF:], self._plan[-N_DOF:]])
        h = self.h
        for k in _TILT:  # the applied tilt keeps its limits exactly (as the classical tracker)
            v, room = self.vel[k], self.tilt_limit - abs(self.pos[k])
            if v * self.pos[k] > 0 and v * v / (2.0 * self.acc_limit) + abs(v) * h >= room:
                u[k] = -math.copysign(self.acc_limit, v)  # brake before the angle limit
            u[k] = min(max(u[k], -self.acc_limit), self.acc_limit)
            u[k] = min(max(u[k], (-self.rate_limit - self.vel[k]) / h), (self.rate_limit - self.vel[k]) / h)
        self._u_prev = u.copy()
        q, qd, qdd = _POSE @ self.pos, _POSE @ self.vel, _POSE @ u
        self.pos = self.pos + self.vel * h + 0.5 * u * h * h
        self.vel = self.vel + u * h
        return q, qd, qdd

    def run(self, f, omega):
        """`step` over N inputs: offsets, rates, accelerations (N, 6)."""
        f, omega = np.asarray(f, dtype=float), np.asarray(omega, dtype=float)
        if not self.params["reference_preview"]:
            out = [self.step(fk, wk) for fk, wk in zip(f, omega)]
        else:  # the future of the given samples (the last one held beyond them), averaged per interval
            cue = self._cue(f, omega)
            last = self._preview_edges[-1]
            padded = np.vstack([cue, np.repeat(cue[-1:], last, axis=0)]) if cue.shape[0] else cue
            csum = np.vstack([np.zeros((1, 6)), np.cumsum(padded, axis=0)])
            e = self._preview_edges
            out = []
            for k in range(cue.shape[0]):
                seg = (csum[k + e[1:]] - csum[k + e[:-1]]) / (e[1:] - e[:-1])[:, None]
                out.append(self.step(f[k], omega[k], preview=seg))
        return tuple(np.array([o[i] for o in out]).reshape(-1, 6) for i in range(3))

    def stats(self) -> dict:
        """Solver statistics of the steps so far: solve time per step [s] (median, max), OSQP
        iterations (median, max), fallback steps."""
        s = np.array(self._solve_s) if self._solve_s else np.zeros(1)
        it = np.array(self._iters) if self._iters else np.zeros(1)
        return {"solve_s_median": float(np.median(s)), "solve_s_max": float(np.max(s)),
                "solve_s_p99": float(np.percentile(s, 99)), "iterations_median": float(np.median(it)),
                "iterations_max": int(np.max(it)), "fallback_steps": int(self._fallbacks),
                "unfinished_steps": int(self._unfinished),
                "blocks_s": [float(v) for v in self.tau]}

    @property
    def blocks_s(self) -> Sequence[float]:
        return tuple(float(v) for v in self.tau)
