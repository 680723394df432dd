"""The vehicle's motion at the reference point: specific force and angular rate over time.

Frame and sign conventions (docs/cueing.md): the vehicle frame is x forward, y left, z up; the
specific force f = a - g [m/s^2] is what an accelerometer at the reference point (the pilot's or
driver's head) reads, so a vehicle at rest has f = (0, 0, +9.81); omega [rad/s] is the vehicle's
angular velocity in the same frame (roll rate about x, pitch rate about y, yaw rate about z).

CSV input (`read_vehicle_csv`): a header naming the columns t_s, f_x, f_y, f_z, omega_x, omega_y,
omega_z (any order), strictly increasing t_s. It is read under the same limits as the pose CSV
(stewart.motion.csv_poses: a regular file of at most MAX_CSV_BYTES, UTF-8, no NUL, each field a
finite number; the message names the file, the row and the column and never echoes the file).
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stewart.core.errors import ConfigError
from stewart.core.files import read_regular_file
from stewart.motion.base import MAX_TIME_S, MIN_DURATION_S
from stewart.motion.csv_poses import HEADER_ECHO_CHARS, MAX_CSV_BYTES

GRAVITY_M_S2 = 9.81  # [m/s^2] the model's gravity (MuJoCo's default, models/scene.xml keeps it)
VEHICLE_COLUMNS = ("t_s", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
MAX_SPECIFIC_FORCE_M_S2 = 1e3  # [m/s^2] ~100 g: beyond any vehicle a motion base could cue
MAX_ANGULAR_RATE_RAD_S = 1e2  # [rad/s]

__all__ = [
    "GRAVITY_M_S2",
    "MAX_ANGULAR_RATE_RAD_S",
    "MAX_SPECIFIC_FORCE_M_S2",
    "VEHICLE_COLUMNS",
    "VehicleMotion",
    "read_vehicle_csv",
    "write_vehicle_csv",
]


@dataclass(frozen=True)
class VehicleMotion:
    """Samples of the vehicle's motion at the reference point (arrays read-only).

    t_s (M,) [s] strictly increasing; specific_force_m_s2 (M, 3) [m/s^2]; angular_rate_rad_s (M, 3)
    [rad/s]; both in the vehicle frame (x forward, y left, z up). `at(t)` interpolates linearly and
    holds the end values outside [t_s[0], t_s[-1]] (before the first sample the vehicle is as at
    its first sample). `name` labels the source (a manoeuvre or a file) in reports.
    """

    t_s: np.ndarray
    specific_force_m_s2: np.ndarray
    angular_rate_rad_s: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.t_s, dtype=float)
        f = np.array(self.specific_force_m_s2, dtype=float)
        w = np.array(self.angular_rate_rad_s, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ConfigError(f"VehicleMotion.t_s has shape {t.shape}; give at least 2 times [s]", key="t_s")
        for name, a, limit in (("specific_force_m_s2", f, MAX_SPECIFIC_FORCE_M_S2),
                               ("angular_rate_rad_s", w, MAX_ANGULAR_RATE_RAD_S)):
            if a.shape != (t.size, 3):
                raise ConfigError(f"VehicleMotion.{name} has shape {a.shape}; give ({t.size}, 3)", key=name)
            if not np.all(np.isfinite(a)) or float(np.max(np.abs(a))) > limit:
                raise ConfigError(f"VehicleMotion.{name} has entries that are not finite or beyond +-{limit:g}; "
                                  "give finite values in SI units", key=name)
        if not np.all(np.isfinite(t)) or np.max(np.abs(t)) > MAX_TIME_S:
            raise ConfigError(f"VehicleMotion.t_s has entries that are not finite or beyond {MAX_TIME_S:g} s",
                              key="t_s")
        if np.any(np.diff(t) < MIN_DURATION_S):
            raise ConfigError(f"VehicleMotion.t_s is not strictly increasing (steps >= {MIN_DURATION_S:g} s); "
                              "give increasing times", key="t_s")
        for name, a in (("t_s", t), ("specific_force_m_s2", f), ("angular_rate_rad_s", w)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def duration_s(self) -> float:
        """Time of the last sample [s]."""
        return float(self.t_s[-1])

    def at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """(specific force (N, 3) [m/s^2], angular rate (N, 3) [rad/s]) at times t [s] (N,)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        f = np.stack([np.interp(t, self.t_s, self.specific_force_m_s2[:, i]) for i in range(3)], axis=1)
        w = np.stack([np.interp(t, self.t_s, self.angular_rate_rad_s[:, i]) for i in range(3)], axis=1)
        return f, w


def _read_text(p: Path) -> str:
    data = read_regular_file(p, MAX_CSV_BYTES, what="vehicle CSV", key="path", fix="resample it to fewer rows")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: is not UTF-8 text (at byte {exc.start}); save it as UTF-8 CSV", key="path") from None
    if "\x00" in text:
        raise ConfigError(f"{p}: holds NUL bytes, so it is not a CSV text file; give a CSV file", key="path")
    return text


def read_vehicle_csv(path: str | os.PathLike) -> VehicleMotion:
    """Read a vehicle-motion CSV (columns VEHICLE_COLUMNS) -> VehicleMotion.

    Raises ConfigError (key "path") naming the file, the row (1-based line) and the column."""
    p = Path(path)
    text = _read_text(p)
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error:
        raise ConfigError(f"{p}: not a readable CSV (a field longer than {csv.field_size_limit()} characters "
                          "or a broken quote); fix the file", key="path") from None
    if not rows:
        raise ConfigError(f"{p}: empty file; give a header row {','.join(VEHICLE_COLUMNS)} and data", key="path")
    header = [h.strip() for h in rows[0]]
    for col in header:
        if col not in VEHICLE_COLUMNS:
            cut = col[:HEADER_ECHO_CHARS] + ("..." if len(col) > HEADER_ECHO_CHARS else "")
            raise ConfigError(f"{p}: row 1: unknown column {cut!r}; columns are {', '.join(VEHICLE_COLUMNS)}",
                              key="path")
    if len(set(header)) != len(header):
        raise ConfigError(f"{p}: row 1: a column is named twice; name each once", key="path")
    missing = [c for c in VEHICLE_COLUMNS if c not in header]
    if missing:
        raise ConfigError(f"{p}: row 1: missing column(s) {', '.join(missing)}; the header must name "
                          f"{', '.join(VEHICLE_COLUMNS)}", key="path")
    idx = [header.index(c) for c in VEHICLE_COLUMNS]
    limits = (MAX_TIME_S,) + (MAX_SPECIFIC_FORCE_M_S2,) * 3 + (MAX_ANGULAR_RATE_RAD_S,) * 3
    data: list[list[float]] = []
    last_line = 0
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ConfigError(f"{p}: row {line}: {len(row)} fields for {len(header)} columns; give one per column",
                              key="path")
        vals = []
        for c, j, lim in zip(VEHICLE_COLUMNS, idx, limits):
            try:
                v = float(row[j]) if len(row[j]) <= 64 else math.nan
            except ValueError:
                v = math.nan
            if not math.isfinite(v) or abs(v) > lim:
                raise ConfigError(f"{p}: row {line}, column {c}: not a finite number within +-{lim:g}; "
                                  "give a finite float in SI units", key="path")
            vals.append(v)
        if data and vals[0] < data[-1][0] + MIN_DURATION_S:
            raise ConfigError(f"{p}: row {line}, column t_s: the time is not {MIN_DURATION_S:g} s or more after "
                              f"the one in row {last_line}; give strictly increasing times", key="path")
        data.append(vals)
        last_line = line
    if len(data) < 2:
        raise ConfigError(f"{p}: {len(data)} data row(s); give at least 2", key="path")
    a = np.array(data)
    return VehicleMotion(t_s=a[:, 0], specific_force_m_s2=a[:, 1:4], angular_rate_rad_s=a[:, 4:7], name=p.name)


def write_vehicle_csv(path: str | os.PathLike, motion: VehicleMotion) -> None:
    """Write a VehicleMotion as a vehicle CSV (exact float reprs)."""
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(VEHICLE_COLUMNS)
        for t, f, om in zip(motion.t_s, motion.specific_force_m_s2, motion.angular_rate_rad_s):
            w.writerow([repr(float(t))] + [repr(float(v)) for v in f] + [repr(float(v)) for v in om])
