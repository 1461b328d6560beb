"""DC motor (eq. 22) and the tail actuation theta1 = A sin(phase) (eq. 11).

Interpretation (docs/model.md, "Eq. 22"): eq. 22 is read literally as the motor's
torque-speed line with f in Hz, f = slope * T + intercept. Its valid range is from no load
(T = 0, f = intercept) to stall (T = -intercept / slope, f = 0). A torque command outside
that range is clamped to it: a negative torque to 0 (the line does not model driving the
motor backwards), a torque past stall to the stall torque (the tail stands still).

The phase is integrated from the frequency, so theta1 stays continuous (and its rate jumps
only by the change of frequency) when the torque changes.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .parameters import ParameterError, Parameters

__all__ = [
    "MotorCurve",
    "TorqueSchedule",
    "PhaseActuation",
    "ActuationSample",
    "load_torque_schedule",
]

ActuationSample = tuple[float, float, float]  # theta1 [rad], rate [rad/s], acceleration [rad/s^2]


@dataclass(frozen=True)
class MotorCurve:
    """Eq. 22: f [Hz] = slope [Hz/(N m)] * T [N m] + intercept [Hz], valid for 0 <= T <= stall."""

    slope: float
    intercept: float

    @classmethod
    def from_parameters(cls, params: Parameters) -> "MotorCurve":
        return cls(params["motor.curve_slope"], params["motor.curve_intercept"])

    @property
    def stall_torque(self) -> float:
        """Torque at which eq. 22 gives f = 0 [N m]."""
        return -self.intercept / self.slope

    def clamp(self, torque: float) -> float:
        """The torque limited to the curve's range [0, stall]. Non-finite input is an error."""
        if not math.isfinite(torque):
            raise ValueError(f"motor torque {torque!r} is not finite")
        return min(max(torque, 0.0), self.stall_torque)

    def frequency(self, torque: float) -> float:
        """Tail-beat frequency [Hz] for a torque command [N m], clamped to the curve (eq. 22)."""
        return self.slope * self.clamp(torque) + self.intercept

    def torque_for_frequency(self, frequency: float) -> float:
        """Inverse of eq. 22 [N m], for 0 <= f <= intercept."""
        if not 0.0 <= frequency <= self.intercept:
            raise ValueError(
                f"frequency {frequency!r} Hz is outside the motor curve's range [0, {self.intercept:g}] Hz")
        return (frequency - self.intercept) / self.slope


class TorqueSchedule:
    """A piecewise-constant torque command: ``torques[i]`` applies from ``times[i]`` on [s, N m]."""

    def __init__(self, times: Sequence[float], torques: Sequence[float]):
        times = [float(t) for t in times]
        torques = [float(q) for q in torques]
        if not times or len(times) != len(torques):
            raise ValueError("a torque schedule needs as many times as torques, at least one")
        if times[0] != 0.0:
            raise ValueError(f"a torque schedule starts at t = 0 s, not {times[0]!r}")
        for i, (t, q) in enumerate(zip(times, torques)):
            if not math.isfinite(t) or not math.isfinite(q):
                raise ValueError(f"torque schedule row {i + 1}: time {t!r}, torque {q!r} must be finite")
            if i and t <= times[i - 1]:
                raise ValueError(f"torque schedule row {i + 1}: time {t!r} s does not increase")
        self.times = tuple(times)
        self.torques = tuple(torques)

    @classmethod
    def constant(cls, torque: float) -> "TorqueSchedule":
        return cls([0.0], [torque])

    def torque_at(self, t: float) -> float:
        return self.torques[max(bisect.bisect_right(self.times, t) - 1, 0)]

    def __repr__(self) -> str:
        return f"TorqueSchedule(times={self.times}, torques={self.torques})"


def load_torque_schedule(path: str | Path) -> TorqueSchedule:
    """Read a torque schedule: a CSV with a header ``time,torque`` (s, N m), one row per change."""
    import csv

    path = Path(path)
    try:
        with path.open(newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as err:
        raise ParameterError(f"cannot read torque schedule '{path}': {err.strerror}") from None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows or [c.strip() for c in rows[0]] != ["time", "torque"]:
        raise ParameterError(f"{path}: line 1 must be the header 'time,torque' (s, N m)")
    times, torques = [], []
    for number, row in enumerate(rows[1:], start=2):
        try:
            t, q = (float(c) for c in row)
        except ValueError:
            raise ParameterError(f"{path}: line {number}: expected two numbers, got {row!r}") from None
        times.append(t)
        torques.append(q)
    try:
        return TorqueSchedule(times, torques)
    except ValueError as err:
        raise ParameterError(f"{path}: {err}") from None


class PhaseActuation:
    """theta1(t) = A sin(phase(t)), phase' = 2 pi f(T(t)) (eqs. 11, 22), phase(0) = 0.

    ``sample(t)`` is exact (closed form per constant-torque segment), so an integrator can
    ask for any sub-step time.
    """

    def __init__(self, amplitude: float, curve: MotorCurve, schedule: TorqueSchedule):
        self.amplitude = amplitude
        self.curve = curve
        self.schedule = schedule
        self.frequencies = tuple(curve.frequency(q) for q in schedule.torques)
        phases = [0.0]
        for i in range(1, len(schedule.times)):
            span = schedule.times[i] - schedule.times[i - 1]
            phases.append(phases[-1] + 2.0 * math.pi * self.frequencies[i - 1] * span)
        self.start_phases = tuple(phases)

    @classmethod
    def from_parameters(cls, params: Parameters, schedule: TorqueSchedule | float) -> "PhaseActuation":
        if not isinstance(schedule, TorqueSchedule):
            schedule = TorqueSchedule.constant(float(schedule))
        return cls(params["motor.amplitude"], MotorCurve.from_parameters(params), schedule)

    def _segment(self, t: float) -> int:
        return max(bisect.bisect_right(self.schedule.times, t) - 1, 0)

    def phase(self, t: float) -> float:
        i = self._segment(t)
        return self.start_phases[i] + 2.0 * math.pi * self.frequencies[i] * (t - self.schedule.times[i])

    def frequency(self, t: float) -> float:
        return self.frequencies[self._segment(t)]

    def sample(self, t: float) -> ActuationSample:
        """(theta1, theta1_rate, theta1_accel) at time t [rad, rad/s, rad/s^2]."""
        i = self._segment(t) if len(self.start_phases) > 1 else 0
        omega = 2.0 * math.pi * self.frequencies[i]
        phase = self.start_phases[i] + omega * (t - self.schedule.times[i])
        s, c = math.sin(phase), math.cos(phase)
        a = self.amplitude
        return a * s, a * omega * c, -a * omega * omega * s

    __call__ = sample

    def sample_array(self, t):
        """sample() over an array of times: arrays (theta1, rate, accel)."""
        import numpy as np

        t = np.asarray(t, dtype=float)
        seg = np.clip(np.searchsorted(self.schedule.times, t, side="right") - 1, 0, None)
        omega = 2.0 * math.pi * np.asarray(self.frequencies)[seg]
        phase = np.asarray(self.start_phases)[seg] + omega * (t - np.asarray(self.schedule.times)[seg])
        s, c = np.sin(phase), np.cos(phase)
        return self.amplitude * s, self.amplitude * omega * c, -self.amplitude * omega * omega * s

    def frequency_array(self, t):
        import numpy as np

        seg = np.clip(np.searchsorted(self.schedule.times, np.asarray(t, float), side="right") - 1, 0, None)
        return np.asarray(self.frequencies)[seg]
