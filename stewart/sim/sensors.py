"""The signals a rig has: one sensor model between the plant and every controller.

Per control instant t_k and leg (docs/sensors.md):

- length transducer: the true leg length `delay` control periods ago, plus white noise (1 sigma
  `position_noise_m`), quantised to the resolution `quantization_m`;
- velocity: ESTIMATED from that length signal by one filter, the same for every controller (there
  is no velocity sensor): a second-order Butterworth low-pass differentiator
      H(s) = w^2 s / (s^2 + sqrt(2) w s + w^2),    w = 2 pi velocity_cutoff_hz,
  discretised by the bilinear transform without prewarping (so the derivative's gain is exact at
  low frequency: |H| -> omega), run at the control rate; plus optional white noise
  `velocity_noise_m_s` on the estimate;
- pressure transducers: a first-order low-pass of bandwidth `pressure_bandwidth_hz` (exact for a
  sampled input: y += (1 - exp(-2 pi f dt)) (p - y)), plus white noise `pressure_noise_pa`. The
  pressures read are the columns PRESSURE_COLUMNS of the loop's pressure readout
  (stewart.sim.plant_effects.pressure_readout: the chambers, or with `[hose]` the pressures at its
  `pressure_sensing` point).

`ideal=True` gives the exact signals (true length, the simulator's joint velocity, the chamber
pressures): for studies of the laws themselves.

The noise of a whole run is drawn at once, before the loop, from the run's seeded generator
(`draw_noise`), so the reference loop (`measure`, numpy) and the compiled loop (`sense_row`,
numba) compute the same numbers, and every controller of a scenario sees the same noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from stewart.core import checks
from stewart.core.errors import ConfigError

# Columns of the pressure readout (stewart.sim.plant_effects.pressure_readout, (n, 2): cap and rod
# side) that the pressure transducers read.
PRESSURE_COLUMNS = (0, 1)

# [Hz] default velocity-estimator cutoff and the largest share of the control rate it may take.
DEFAULT_VELOCITY_CUTOFF_HZ = 250.0
MAX_CUTOFF_FRACTION = 0.125  # the default: at most an eighth of the control rate
# Noise columns per row: 6 length, 6 velocity, 6 cap-side and 6 rod-side pressure values.
N_NOISE = 24
# Layout of the compiled configuration vector (`SensorModel.config`).
(C_IDEAL, C_SIG_X, C_QUANT, C_DELAY, C_B0, C_B1, C_B2, C_A1, C_A2, C_SIG_V, C_ALPHA_P, C_SIG_P,
 C_SIZE) = range(13)


def _number(name: str, value, *, positive=False, maximum=None) -> float:
    return checks.number(value, name, label=f"SensorModel.{name}", nonnegative=not positive,
                         positive=positive, maximum=maximum)


@dataclass(frozen=True)
class SensorModel:
    """The leg-length, velocity and pressure signals the controllers get (module docstring).

    Defaults are a rig's (docs/sensors.md gives the sources): 1 um length resolution, 0.5 um
    noise (1 sigma), no extra delay; velocity cutoff None = 250 Hz, at most an eighth of the control
    rate; pressure noise 25 kPa (1 sigma: 0.1 % of a 250 bar transducer), bandwidth 1 kHz.
    ideal=True: the exact signals (the other fields are then not used).
    """

    ideal: bool = False
    position_noise_m: float = 0.5e-6
    quantization_m: float = 1e-6
    position_delay_s: float = 0.0
    velocity_cutoff_hz: float | None = None
    velocity_noise_m_s: float = 0.0
    pressure_noise_pa: float = 25e3
    pressure_bandwidth_hz: float = 1000.0

    def __post_init__(self):
        if not isinstance(self.ideal, bool):
            raise ConfigError(f"SensorModel.ideal must be true or false, got {checks.show(self.ideal)}",
                              key="ideal")
        # Limits beyond any real transducer (1 m of noise on a 0.5 m stroke); a quantisation step
        # below 1e-12 m would overflow x / step.
        for name, top in (("position_noise_m", 1.0), ("quantization_m", 1.0), ("position_delay_s", 1.0),
                          ("velocity_noise_m_s", 100.0), ("pressure_noise_pa", 1e9)):
            object.__setattr__(self, name, _number(name, getattr(self, name), maximum=top))
        if 0 < self.quantization_m < 1e-12:
            raise ConfigError(f"SensorModel.quantization_m = {self.quantization_m!r} m is below 1e-12 m; give 0 "
                              "(no quantisation) or a step >= 1e-12 m", key="quantization_m")
        if self.velocity_cutoff_hz is not None:
            object.__setattr__(self, "velocity_cutoff_hz",
                               _number("velocity_cutoff_hz", self.velocity_cutoff_hz, positive=True, maximum=1e6))
        object.__setattr__(self, "pressure_bandwidth_hz",
                           _number("pressure_bandwidth_hz", self.pressure_bandwidth_hz, positive=True,
                                   maximum=1e9))

    @classmethod
    def exact(cls) -> SensorModel:
        """The exact signals (ideal=True)."""
        return cls(ideal=True)

    @property
    def noisy(self) -> bool:
        """Whether a run draws noise (a non-ideal model with any noise > 0)."""
        return not self.ideal and (self.position_noise_m > 0 or self.velocity_noise_m_s > 0
                                   or self.pressure_noise_pa > 0)

    def cutoff_hz(self, control_dt_s: float) -> float:
        """The velocity estimator's cutoff [Hz] at this control period [s]; ConfigError when a given
        cutoff is above a quarter of the control rate (the bilinear filter is then far from its
        analog shape)."""
        rate = 1.0 / control_dt_s
        if self.velocity_cutoff_hz is None:
            return min(DEFAULT_VELOCITY_CUTOFF_HZ, MAX_CUTOFF_FRACTION * rate)
        if self.velocity_cutoff_hz > 0.25 * rate:
            raise ConfigError(
                f"velocity_cutoff_hz = {self.velocity_cutoff_hz:g} Hz is above a quarter of the control rate "
                f"({rate:g} Hz); give at most {0.25 * rate:g} Hz or leave it out (default "
                f"{DEFAULT_VELOCITY_CUTOFF_HZ:g} Hz, at most an eighth of the rate)", key="velocity_cutoff_hz")
        return self.velocity_cutoff_hz

    def delay_rows(self, control_dt_s: float) -> int:
        """position_delay_s in control periods; ConfigError unless a whole multiple of the period."""
        n = self.position_delay_s / control_dt_s
        rows = round(n)
        if abs(n - rows) > 1e-6:
            raise ConfigError(
                f"position_delay_s = {self.position_delay_s:g} s is not a whole multiple of the control period "
                f"({control_dt_s:g} s: the length is sampled with the control loop); give "
                f"{rows * control_dt_s:g} s", key="position_delay_s")
        return int(rows)

    def config(self, control_dt_s: float) -> np.ndarray:
        """The float vector `sense_row` and `measure` read (layout C_*)."""
        c = np.zeros(C_SIZE)
        c[C_IDEAL] = 1.0 if self.ideal else 0.0
        if self.ideal:
            return c
        c[C_SIG_X], c[C_QUANT] = self.position_noise_m, self.quantization_m
        c[C_DELAY] = self.delay_rows(control_dt_s)
        c[C_B0:C_A2 + 1] = velocity_filter(self.cutoff_hz(control_dt_s), control_dt_s)
        c[C_SIG_V] = self.velocity_noise_m_s
        c[C_ALPHA_P] = -math.expm1(-2.0 * math.pi * self.pressure_bandwidth_hz * control_dt_s)
        c[C_SIG_P] = self.pressure_noise_pa
        return c


def velocity_filter(cutoff_hz: float, dt_s: float) -> np.ndarray:
    """(b0, b1, b2, a1, a2) of the velocity estimator: H(s) = w^2 s/(s^2 + sqrt(2) w s + w^2) by the
    bilinear transform s = K (1 - z^-1)/(1 + z^-1), K = 2/dt (no prewarping):

        H(z) = b0 (1 - z^-2) / (1 + a1 z^-1 + a2 z^-2),  D = K^2 + sqrt(2) w K + w^2,
        b0 = w^2 K / D,  a1 = 2 (w^2 - K^2) / D,  a2 = (K^2 - sqrt(2) w K + w^2) / D.
    """
    w = 2.0 * math.pi * cutoff_hz
    k = 2.0 / dt_s
    r2 = math.sqrt(2.0)
    d = k * k + r2 * w * k + w * w
    b0 = w * w * k / d
    return np.array([b0, 0.0, -b0, 2.0 * (w * w - k * k) / d, (k * k - r2 * w * k + w * w) / d])


def frequency_response(coefficients, freq_hz, dt_s: float) -> np.ndarray:
    """H(e^{j omega dt}) of the estimator [1/s] (the closed form of `velocity_filter`'s H(z))."""
    b0, b1, b2, a1, a2 = coefficients
    z1 = np.exp(-1j * 2.0 * np.pi * np.asarray(freq_hz, dtype=float) * dt_s)
    return (b0 + b1 * z1 + b2 * z1**2) / (1.0 + a1 * z1 + a2 * z1**2)


def draw_noise(sensor: SensorModel, rng: np.random.Generator, n_rows: int, out=None) -> np.ndarray:
    """Standard normals (n_rows, 24) of a run (per row: 6 length, 6 velocity, 6 p1, 6 p2), or one row of
    zeros when the model draws none; both loops scale the same numbers. out: an (n_rows, 24) float64
    array to fill (the same numbers), e.g. on another thread (numpy fills it without the GIL)."""
    if not sensor.noisy:
        return np.zeros((1, N_NOISE))
    return rng.standard_normal((n_rows, N_NOISE), out=out)


def new_state(n_legs: int = 6) -> np.ndarray:
    """The sensor model's state (4, n_legs): the estimator's two delay states, the two filtered
    pressures; set at row 0 (start at rest)."""
    return np.zeros((4, n_legs))


# ------------------------------------------------------------------ the readable twin (numpy)
def measure(row: int, cfg: np.ndarray, noise: np.ndarray, pos: np.ndarray, vel: np.ndarray, p1: np.ndarray,
            p2: np.ndarray, state: np.ndarray):
    """The measured (length [m], velocity [m/s], p1 [Pa], p2 [Pa]) (n_legs,) at control row `row`.

    pos, vel: the recorded TRUE lengths and velocities (rows <= `row` filled); p1, p2: the true
    pressures now; state: `new_state()`, updated in place. What `sense_row` computes, operation
    for operation."""
    if cfg[C_IDEAL] != 0.0:
        return pos[row].copy(), vel[row].copy(), p1.copy(), p2.copy()
    z = noise[row] if noise.shape[0] > 1 else noise[0]
    src = row - int(cfg[C_DELAY])
    x = pos[max(src, 0)].copy()
    if cfg[C_SIG_X] > 0.0:
        x = x + cfg[C_SIG_X] * z[0:6]
    if cfg[C_QUANT] > 0.0:
        x = np.rint(x / cfg[C_QUANT]) * cfg[C_QUANT]
    b0, b1, b2, a1, a2 = cfg[C_B0], cfg[C_B1], cfg[C_B2], cfg[C_A1], cfg[C_A2]
    if row == 0:  # at rest: the states of a constant input with zero output
        state[0] = (b1 + b2) * x
        state[1] = b2 * x
        state[2] = p1
        state[3] = p2
    y = b0 * x + state[0]
    state[0] = b1 * x - a1 * y + state[1]
    state[1] = b2 * x - a2 * y
    v = y
    if cfg[C_SIG_V] > 0.0:
        v = v + cfg[C_SIG_V] * z[6:12]
    alpha = cfg[C_ALPHA_P]
    if row > 0:
        state[2] = state[2] + alpha * (p1 - state[2])
        state[3] = state[3] + alpha * (p2 - state[3])
    m1, m2 = state[2].copy(), state[3].copy()
    if cfg[C_SIG_P] > 0.0:
        m1 = m1 + cfg[C_SIG_P] * z[12:18]
        m2 = m2 + cfg[C_SIG_P] * z[18:24]
    return x, v, m1, m2


# ------------------------------------------------------------------ the compiled step (numba)
@njit(cache=True, nogil=True)
def sense_row(row, cfg, noise, pos, vel, leg_state, i_p1, i_p2, state, xm, vm, pm1, pm2):
    """`measure` for the compiled loop: writes xm, vm, pm1, pm2 (n_legs,) from the recorded true
    lengths/velocities `pos`, `vel` and the leg state's pressure columns i_p1, i_p2."""
    n = xm.shape[0]
    if cfg[C_IDEAL] != 0.0:
        for k in range(n):
            xm[k] = pos[row, k]
            vm[k] = vel[row, k]
            pm1[k] = leg_state[k, i_p1]
            pm2[k] = leg_state[k, i_p2]
        return
    zr = row if noise.shape[0] > 1 else 0
    src = row - int(cfg[C_DELAY])
    if src < 0:
        src = 0
    sig_x, quant, sig_v, sig_p, alpha = cfg[C_SIG_X], cfg[C_QUANT], cfg[C_SIG_V], cfg[C_SIG_P], cfg[C_ALPHA_P]
    b0, b1, b2, a1, a2 = cfg[C_B0], cfg[C_B1], cfg[C_B2], cfg[C_A1], cfg[C_A2]
    for k in range(n):
        x = pos[src, k]
        if sig_x > 0.0:
            x = x + sig_x * noise[zr, k]
        if quant > 0.0:
            x = np.rint(x / quant) * quant
        q1 = leg_state[k, i_p1]
        q2 = leg_state[k, i_p2]
        if row == 0:
            state[0, k] = (b1 + b2) * x
            state[1, k] = b2 * x
            state[2, k] = q1
            state[3, k] = q2
        y = b0 * x + state[0, k]
        state[0, k] = b1 * x - a1 * y + state[1, k]
        state[1, k] = b2 * x - a2 * y
        v = y
        if sig_v > 0.0:
            v = v + sig_v * noise[zr, 6 + k]
        if row > 0:
            state[2, k] = state[2, k] + alpha * (q1 - state[2, k])
            state[3, k] = state[3, k] + alpha * (q2 - state[3, k])
        m1 = state[2, k]
        m2 = state[3, k]
        if sig_p > 0.0:
            m1 = m1 + sig_p * noise[zr, 12 + k]
            m2 = m2 + sig_p * noise[zr, 18 + k]
        xm[k] = x
        vm[k] = v
        pm1[k] = m1
        pm2[k] = m2
