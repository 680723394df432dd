"""Adaptive fuzzy sliding mode control (paper eq. 9-18, 25, 26), vectorised over N channels.

Sign convention (afsmc.md 1.4, left column, = Liu chap8_7): e = x - x_ref, s = lambda1 e + e_dot,

    u = (1/g_hat) (-f_hat + a_ref - lambda1 e_dot - h_hat(s))
    theta_f' = +r1 s xi(x),  theta_g' = +r2 s xi(x) u,  theta_h' = +r3 s phi(s)

so that s' = (f - f_hat) + (g - g_hat) u - h_hat + d and V = s^2/2 + sum |theta - theta*|^2/(2 r)
has V' = s w - s h(s | theta_h*) (eq. 20-22 with consistent signs). A positive s means "too far out
or moving out too fast", and -lambda1 e_dot - h_hat then lowers u.

Two modes (docs/controllers.md gives the reasons and the measured effect of each change):

- `mode="paper"`: eq. 17/18 as printed: f_hat = theta_f^T xi, g_hat = theta_g^T xi, h_hat =
  theta_h^T phi; eq. 25/26 sets on the raw SI state and raw s (including the decreasing "positive"
  s-set), r1 = 0.5, r2 = 0.1, r3 = 1, lambda1 = 5, every theta(0) = 0.1 (Liu's code). No
  projection. On the paper's plant (b ~ 8.9e5) it cannot work (afsmc.md 3.4); a non-finite command
  is returned as NaN (not clipped into a finite one) so that the simulation loop stops cleanly.
- `mode="corrected"` (default):
  * increasing positive s-set; x, v scaled to the universe by (x - x_center)/x_range, v/v_range
    and clipped (the basis never vanishes); s scaled by s_ref;
  * f_hat = f0(x) + theta_f^T xi with the nominal f0 = -a0 x - a1 v, |theta_f,l| <= f_max;
  * g_hat = b theta_g^T xi with theta_g,l projected into [theta_g_min, theta_g_max]; since xi >= 0
    and sum xi = 1, b theta_g_min <= g_hat <= b theta_g_max for any input;
  * theta_h(0) = [-eta0, 0, eta0] (h_hat ~ eta0 sgn(s) from t = 0), |theta_h,k| <= h_max;
  * a linear reaching term -k_s s in the bracket: the Z-set makes h_hat flat around s = 0, where the
    adaptive laws alone are pure integrators of s (undamped); k_s adds -k_s s^2 to V';
  * optional sigma-modification (theta' = r(s xi - sigma (theta - theta(0))), leakage towards
    the initial guess) and a dead zone |s| < dead_zone
    in which adaptation stops (both off by default).

Discretisation at dt: the command is computed from theta_k, then theta_{k+1} = proj(theta_k +
dt theta'_k) (explicit Euler) with the applied (clipped) command in the theta_g law.

For the six legs: the controller sees absolute leg lengths (~1.35 m), so pass `x_center` (the
mid-stroke length [m]), `x_range` (half the excursion plus margin [m]), `v_range` [m/s] and a
`plant=NominalPlant.leg_velocity_source(Kv, lam)`; eta0, f_max, s_ref scale with the plant
(docs/controllers.md, "Scaling to the legs").
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import numpy as np

from controllers import afsmc_kernel as kernel
from controllers.afsmc_kernel import corrected_step, loop_step
from controllers.afsmc_params import CORRECTED_DEFAULTS, MODES, PAPER_DEFAULTS, _h_rate
from controllers.base import CompiledStep, Controller
from controllers.checks import check_choice, check_real
from controllers.errors import ParameterError
from controllers.fuzzy import FuzzyBasis
from controllers.nominal import NominalPlant

_ESTIMATES = ("f_hat", "g_hat", "h_hat", "s")


class AFSMC(Controller):
    """Adaptive fuzzy sliding mode controller, N independent channels.

    AFSMC(n_channels, dt [s], plant=NominalPlant | None (paper's plant), *, u_max=1.0,
          mode="corrected" | "paper", lambda1 [1/s], r1, r2, r3 (adaptation rates), ...)
    See PAPER_DEFAULTS / CORRECTED_DEFAULTS for every parameter, its unit and default.
    """

    name = "afsmc"

    # [1/s] position-loop gain Kv * kp on a leg: below 2 xi_h omega_h ~ 7 1/s (the hydraulic null
    # damping, xi_h ~ 0.02 at omega_h ~ 177 rad/s, hydraulics.md 2.6) with margin; docs/controllers.md.
    LEG_LOOP_GAIN = 4.0

    @classmethod
    def leg_defaults(cls, plant, mid_stroke_length_m: float, stroke_m: float, mode: str = "corrected", **fixed) -> dict:
        """Corrected AFSMC on a hydraulic leg (docs/controllers.md, "On the legs"); the paper's
        mode keeps its printed gains."""
        if mode != "corrected":
            return {}
        extra = {} if fixed.get("leg") is None else {"leg": fixed["leg"]}
        lam = plant.a1  # [1/s] the nominal lag rate; the bounds below are velocities times lam
        return {
            **extra,
            # lambda1 = the nominal lag rate: with f0 = -lam v the measured velocity cancels out of
            # the command (u = v_ref/Kv + a_ref/(lam Kv) - ...), so no velocity feedback excites
            # the oil column (platform-findings.md).
            "lambda1": lam,
            "k_s": cls.LEG_LOOP_GAIN,  # [1/s] linear reaching term -> P gain k_s on e
            "x_center": mid_stroke_length_m,
            "x_range": 0.6 * stroke_m,  # [m] stroke/2 + 20 %
            "v_range": 0.5,  # [m/s] ~ 0.7 of the leg's no-load speed
            # [m/s] switching sets act beyond |s| ~ 3 s_ref, i.e. |e| ~ 25 mm: a large-error safety
            "s_ref": lam / 120.0 * 1.0,
            # f and h act on the command as f/lam, h/lam [m/s]; their sizes are velocities times lam
            # (3.6, 50 and 50 m/s^2 at the former lam = 120 1/s):
            "eta0": lam / 120.0 * 3.6,  # [m/s^2] lam * 0.03 m/s: 10 % of a 0.3 m/s leg speed
            "h_max": lam / 120.0 * 50.0,  # [m/s^2] lam * 0.42 m/s
            "f_max": lam / 120.0 * 50.0,  # [m/s^2] residual of f: 0.42 m/s of velocity error
            # Adaptation rates: theta_f and theta_h integrate s = lam e + e', an integral gain r on e
            # (whatever lam) and a P-like gain r/lam < loop gain: no oil-column limit cycle (hold and
            # kick). theta_h's mode e'' + (k_s + r3/lam) e' + r3 e = 0 keeps the damping it had in the
            # design at lam = 120 1/s (r3 = 150, `_h_rate`). theta_g's rate r2 s u grows with lam
            # through s; held at r2 lam (21 at lam = 339) the g estimate winds up while a valve
            # saturates on a heavy payload (heavy_offset_payload: bursts from 6 s, 1.6 mm); r2 =
            # 60 (120/lam)^2 (7.5 at 339, 60 at 120) runs burst-free (docs/controllers.md).
            "r1": 150.0,
            "r2": 60.0 * (120.0 / lam) ** 2,
            "r3": _h_rate(lam, cls.LEG_LOOP_GAIN),
        }

    @classmethod
    def tunable_parameters(cls, mode: str = "corrected", **fixed) -> dict:
        """`stewart tune` (corrected mode): every gain (docs/controllers.md "Tuning ranges"): the
        surface slope, reaching gain, the three adaptation rates, the switching term's size and
        layer, the optional dynamic pressure feedback (0: off)."""
        if mode != "corrected":
            return {}
        return {"lambda1": (20.0, 500.0, "log"), "k_s": (0.5, 100.0, "log"), "r1": (10.0, 1e4, "log"),
                "r2": (1.0, 1e3, "log"), "r3": (10.0, 1e4, "log"), "eta0": (0.1, 20.0, "log"),
                "s_ref": (0.01, 5.0, "log"), "pressure_gain": (0.0, 3e-5, "linear"),
                "hp_tau": (0.002, 0.3, "log")}

    def __init__(
        self,
        n_channels: int,
        dt: float,
        plant: NominalPlant | None = None,
        *,
        u_max: float | None = None,
        mode: str = "corrected",
        lambda1: float | None = None,
        r1: float | None = None,
        r2: float | None = None,
        r3: float | None = None,
        theta0: float | None = None,
        x_center: float | None = None,
        x_range: float | None = None,
        v_range: float | None = None,
        width: float | None = None,
        s_ref: float | None = None,
        eta0: float | None = None,
        h_max: float | None = None,
        f_max: float | None = None,
        theta_g_min: float | None = None,
        theta_g_max: float | None = None,
        theta_g0: float | None = None,
        k_s: float | None = None,
        sigma: float | None = None,
        dead_zone: float | None = None,
        single_rule: bool | None = None,
        leg=None,
        force_feedforward: bool | None = None,
        pressure_gain: float | None = None,
        hp_tau: float | None = None,
    ):
        super().__init__(n_channels, dt)
        own = "AFSMC"
        self.mode = check_choice(own, "mode", mode, MODES)
        self.name = "afsmc" if self.mode == "corrected" else "afsmc_paper"
        given = {
            k: v for k, v in locals().items() if k in CORRECTED_DEFAULTS or k in PAPER_DEFAULTS
        }
        given = {k: v for k, v in given.items() if v is not None}
        defaults = CORRECTED_DEFAULTS if self.mode == "corrected" else PAPER_DEFAULTS
        foreign = sorted(set(given) - set(defaults))
        if foreign:
            raise ParameterError(
                f"AFSMC: parameter(s) {', '.join(foreign)} not used in mode={self.mode!r}; "
                f"valid: {', '.join(sorted(defaults))}"
            )
        p = {**defaults, **given}
        if plant is None:
            plant = NominalPlant.paper()
        if not isinstance(plant, NominalPlant):
            raise ParameterError(f"AFSMC.plant must be a NominalPlant or None, got {plant!r}")
        self.plant = plant

        self.u_max = check_real(own, "u_max", p["u_max"], lo=0.0, lo_open=True)
        self.lambda1 = check_real(own, "lambda1", p["lambda1"], lo=0.0, lo_open=True, unit="[1/s]")
        self.r1 = check_real(own, "r1", p["r1"], lo=0.0)
        self.r2 = check_real(own, "r2", p["r2"], lo=0.0)
        self.r3 = check_real(own, "r3", p["r3"], lo=0.0)
        if self.mode == "paper":
            self.theta0 = check_real(own, "theta0", p["theta0"])
            self.basis = FuzzyBasis.paper()
        else:
            self.x_center = check_real(own, "x_center", p["x_center"], unit="[m]")
            self.x_range = check_real(
                own, "x_range", p["x_range"], lo=0.0, lo_open=True, unit="[m]"
            )
            self.v_range = check_real(
                own, "v_range", p["v_range"], lo=0.0, lo_open=True, unit="[m/s]"
            )
            self.width = check_real(own, "width", p["width"], lo=0.0, lo_open=True)
            self.s_ref = check_real(own, "s_ref", p["s_ref"], lo=0.0, lo_open=True, unit="[m/s]")
            self.h_max = check_real(own, "h_max", p["h_max"], lo=0.0, lo_open=True, unit="[m/s^2]")
            self.eta0 = check_real(own, "eta0", p["eta0"], lo=0.0, hi=self.h_max, unit="[m/s^2]")
            self.f_max = check_real(own, "f_max", p["f_max"], lo=0.0, unit="[m/s^2]")
            self.theta_g_min = check_real(
                own, "theta_g_min", p["theta_g_min"], lo=0.0, lo_open=True
            )
            self.theta_g_max = check_real(
                own, "theta_g_max", p["theta_g_max"], lo=self.theta_g_min, unit="(>= theta_g_min)"
            )
            self.theta_g0 = check_real(
                own,
                "theta_g0",
                p["theta_g0"],
                lo=self.theta_g_min,
                hi=self.theta_g_max,
                unit="(within [theta_g_min, theta_g_max])",
            )
            self.k_s = check_real(own, "k_s", p["k_s"], lo=0.0, unit="[1/s]")
            self.sigma = check_real(own, "sigma", p["sigma"], lo=0.0, unit="[1/s]")
            self.dead_zone = check_real(own, "dead_zone", p["dead_zone"], lo=0.0, unit="[m/s]")
            self.single_rule = bool(p["single_rule"])
            self.basis = FuzzyBasis.corrected(
                self.x_center, self.x_range, self.v_range, self.s_ref, self.width,
                single_rule=self.single_rule,
            )
            self.force_feedforward = bool(p["force_feedforward"])
            self.pressure_gain = check_real(own, "pressure_gain", p["pressure_gain"], lo=0.0,
                                            unit="[m/s per N]")
            self.hp_tau = check_real(own, "hp_tau", p["hp_tau"], lo=0.0, lo_open=True, unit="[s]")
            self.leg = p["leg"]
            if (self.force_feedforward or self.pressure_gain) and self.leg is None:
                raise ParameterError("AFSMC: force_feedforward and pressure_gain need the nominal leg "
                                     "(leg=HydraulicLeg; the plan passes it on the platform)")
            self.uses_pressures = self.pressure_gain != 0.0
            self.uses_reference_forces = self.force_feedforward or self.uses_pressures
            self._hp_alpha = -math.expm1(-self.dt / self.hp_tau)
        self.params = {k: p[k] for k in defaults}
        b = plant.b
        self._b_negative = plant.b if plant.b_negative is None else plant.b_negative
        if self.mode == "corrected":
            c = np.zeros(kernel.N_PARAMS)
            c[kernel.LAMBDA1], c[kernel.K_S] = self.lambda1, self.k_s
            c[kernel.A0], c[kernel.A1], c[kernel.B], c[kernel.B_NEG] = plant.a0, plant.a1, b, self._b_negative
            c[kernel.X_CENTER], c[kernel.X_SCALE] = self.x_center, self.x_range
            c[kernel.V_SCALE], c[kernel.S_SCALE], c[kernel.WIDTH] = self.v_range, self.s_ref, self.width
            c[kernel.U_MAX], c[kernel.DT] = self.u_max, self.dt
            c[kernel.R1], c[kernel.R2], c[kernel.R3] = self.r1, self.r2, self.r3
            c[kernel.F_MAX], c[kernel.G_MIN], c[kernel.G_MAX] = self.f_max, self.theta_g_min, self.theta_g_max
            c[kernel.H_MAX], c[kernel.SIGMA], c[kernel.DEAD_ZONE] = self.h_max, self.sigma, self.dead_zone
            c[kernel.THETA_G0] = self.theta_g0
            if self.uses_reference_forces:  # the command is rescaled after the kernel, then clipped
                c[kernel.U_MAX] = math.inf
            self._kernel_params = c
        self.reset()

    @classmethod
    def parameter_defaults(cls, mode: str = "corrected") -> dict[str, Any]:
        """The parameters `mode` accepts and their defaults (plant None = the paper's plant)."""
        check_choice("AFSMC", "mode", mode, MODES)
        return {"plant": None, **(CORRECTED_DEFAULTS if mode == "corrected" else PAPER_DEFAULTS)}

    # ------------------------------------------------------------------------------------------
    def reset(self) -> None:
        n, m = self.n_channels, self.basis.n_rules
        if self.mode == "paper":
            self.theta_f = np.full((n, m), self.theta0)
            self.theta_g = np.full((n, m), self.theta0)
            self.theta_h = np.full((n, 3), self.theta0)
        else:
            self.theta_f = np.zeros((n, m))
            self.theta_g = np.full((n, m), self.theta_g0)
            self._theta_h0 = np.array([-self.eta0, 0.0, self.eta0])
            self.theta_h = np.tile(self._theta_h0, (n, 1))
        self._est_arr = np.full((4, n), np.nan)  # f_hat, g_hat, h_hat, s of the last update
        self._f_prev = None  # force feedforward of the last update [N]
        self._lp = None  # low-passed force error (pressure feedback)

    def estimates(self) -> dict[str, np.ndarray]:
        """f_hat [m/s^2], g_hat [m/s^2 per unit u], h_hat [m/s^2], s [m/s] of the last update, (N,)."""
        return dict(zip(_ESTIMATES, self._est_arr.copy()))

    def compute(self, t, x_ref, v_ref, a_ref, x, v, p1=None, p2=None, f_ref=None) -> np.ndarray:
        if self.mode == "paper":
            return self._compute_numpy(x_ref, v_ref, a_ref, x, v)
        if self.uses_reference_forces:
            return self._compute_with_forces(x_ref, v_ref, a_ref, x, v, p1, p2, f_ref)
        return self._kernel_step(x_ref, v_ref, a_ref, x, v)

    def _compute_with_forces(self, x_ref, v_ref, a_ref, x, v, p1, p2, f_ref) -> np.ndarray:
        """The law with the cascade's information (docs/controllers.md, "AFSMC with the same
        information"): with force feedforward the nominal model x'' = lam (K u - x') gets the
        load-dependent gains K(F_ff) of the pressure-flow relation (the kernel's command, computed
        with the constant nominal gains, is rescaled by K_nominal / K(F_ff) of its sign) and the
        column's compression flow lam F_ff'/k_h enters as a known part of f; pressure feedback
        subtracts k_f HP(F - F_ff) / K as the cascade does."""
        if f_ref is None:
            raise ParameterError("AFSMC.update: force_feedforward / pressure_gain need f_ref [N]")
        leg, lam = self.leg, self.plant.a1
        f_ff = f_ref + leg.friction(v_ref)
        f_rate = np.zeros(self.n_channels) if self._f_prev is None else (f_ff - self._f_prev) / self.dt
        self._f_prev = f_ff
        k_nom_ext, k_nom_ret = self.plant.b / lam, self._b_negative / lam
        if self.force_feedforward:
            a_ref = a_ref + lam * f_rate / leg.hydraulic_stiffness(x_ref)
            k_ext, k_ret = leg.velocity_gains(f_ff)
        else:
            k_ext, k_ret = np.full(self.n_channels, k_nom_ext), np.full(self.n_channels, k_nom_ret)
        u = self._kernel_step(x_ref, v_ref, a_ref, x, v)
        v_cmd = np.where(u >= 0, u * k_nom_ext, u * k_nom_ret)  # the kernel's velocity demand
        if self.uses_pressures:
            if p1 is None or p2 is None:
                raise ParameterError("AFSMC.update: pressure_gain != 0 needs p1 and p2 [Pa]")
            y = leg.force(p1, p2) - f_ff
            if self._lp is None:
                self._lp = y.copy()
            hp = y - self._lp
            self._lp = self._lp + self._hp_alpha * (y - self._lp)
            v_cmd = v_cmd - self.pressure_gain * hp
        u = np.where(v_cmd >= 0, v_cmd / k_ext, v_cmd / k_ret)
        return np.minimum(np.maximum(u, -self.u_max), self.u_max)

    def _kernel_step(self, x_ref, v_ref, a_ref, x, v) -> np.ndarray:
        # Corrected mode: the compiled step (controllers/afsmc_kernel.py), same arithmetic.
        u = np.empty(self.n_channels)
        corrected_step(
            np.ascontiguousarray(x_ref, dtype=float), np.ascontiguousarray(v_ref, dtype=float),
            np.ascontiguousarray(a_ref, dtype=float), np.ascontiguousarray(x, dtype=float),
            np.ascontiguousarray(v, dtype=float), self.theta_f, self.theta_g, self.theta_h,
            self._theta_h0, self.basis._c, self._kernel_params, u, self._est_arr,
        )
        return u

    def compiled_step(self) -> CompiledStep | None:
        """The corrected mode's kernel (controllers.afsmc_kernel.loop_step) on this object's
        theta arrays and estimates; None in paper mode and with the options the kernel does not
        compile (single rule, force feedforward, pressure feedback): those run in the Python loop."""
        if self.mode == "paper" or self.single_rule or self.force_feedforward or self.pressure_gain > 0:
            return None
        args = (self.theta_f, self.theta_g, self.theta_h, self._theta_h0, self.basis._c,
                self._kernel_params)
        return CompiledStep(loop_step, self._est_arr, _ESTIMATES, args)

    def _compute_numpy(self, x_ref, v_ref, a_ref, x, v) -> np.ndarray:
        """The law in numpy: the paper mode, and the readable reference of the compiled step."""
        e = x - x_ref
        e_dot = v - v_ref
        s = self.lambda1 * e + e_dot
        xi = self.basis.xi(x, v)  # (N, 25)
        phi = self.basis.phi(s)  # (N, 3)

        # The paper mode may overflow; its NaN is reported, not raised (errstate costs ~5 us, so
        # only there).
        with np.errstate(all="ignore") if self.mode == "paper" else contextlib.nullcontext():
            f_learned = np.einsum("nl,nl->n", self.theta_f, xi)
            g_unit = np.einsum("nl,nl->n", self.theta_g, xi)
            h_hat = np.einsum("nk,nk->n", self.theta_h, phi)
            if self.mode == "paper":
                f_hat, g_hat = f_learned, g_unit
            else:
                f_hat = -self.plant.a0 * x - self.plant.a1 * v + f_learned
            bracket = -f_hat + a_ref - self.lambda1 * e_dot - h_hat
            if self.mode == "corrected":
                bracket = bracket - self.k_s * s
                # The nominal gain of the command's sign (a single-rod leg retracts slower).
                g_hat = np.where(bracket >= 0, self.plant.b, self._b_negative) * g_unit
            u_raw = bracket / g_hat
            # A non-finite command must reach the caller as non-finite (clip would hide inf).
            u = np.where(
                np.isfinite(u_raw), np.minimum(np.maximum(u_raw, -self.u_max), self.u_max), np.nan
            )
            self._est_arr = np.array([f_hat, g_hat, h_hat, s], dtype=float)
            self._adapt(s, xi, phi, np.where(np.isfinite(u), u, 0.0))
        return u

    def _adapt(self, s, xi, phi, u) -> None:
        dt = self.dt
        if self.mode == "paper":
            self.theta_f = self.theta_f + dt * self.r1 * s[:, None] * xi
            self.theta_g = self.theta_g + dt * self.r2 * (s * u)[:, None] * xi
            self.theta_h = self.theta_h + dt * self.r3 * s[:, None] * phi
            return
        sig = self.sigma
        d_f = s[:, None] * xi
        d_g = (s * u)[:, None] * xi
        d_h = s[:, None] * phi
        if sig:
            d_f = d_f - sig * self.theta_f
            d_g = d_g - sig * (self.theta_g - self.theta_g0)
            d_h = d_h - sig * (self.theta_h - self._theta_h0)
        # Projection onto boxes (each contains theta*), so |theta - theta*| never grows by it.
        # (np.minimum/np.maximum: same as np.clip, a fraction of its call overhead.)
        th_f = np.minimum(np.maximum(self.theta_f + (dt * self.r1) * d_f, -self.f_max), self.f_max)
        th_g = np.minimum(
            np.maximum(self.theta_g + (dt * self.r2) * d_g, self.theta_g_min), self.theta_g_max
        )
        th_h = np.minimum(np.maximum(self.theta_h + (dt * self.r3) * d_h, -self.h_max), self.h_max)
        if self.dead_zone > 0:  # dead zone: freeze the channels with |s| < dead_zone
            frozen = (np.abs(s) < self.dead_zone)[:, None]
            th_f = np.where(frozen, self.theta_f, th_f)
            th_g = np.where(frozen, self.theta_g, th_g)
            th_h = np.where(frozen, self.theta_h, th_h)
        self.theta_f, self.theta_g, self.theta_h = th_f, th_g, th_h
