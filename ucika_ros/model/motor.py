"""DC motor (eq. 22) and the tail actuation theta1 = A sin(phase) (eq. 11).

Interpretation (docs/model.md, "Eq. 22"): eq. 22 is read literally as the motor's
torque-speed line with f in Hz, f = slope * T + intercept. Its valid range is from no load
(T = 0, f = intercept) to stall (T = -intercept / slope, f = 0). A torque command outside
that range is clamped to it: a negative torque to 0 (the line does not model driving the
motor backwards), a torque past stall to the stall torque (the tail stands still).

The phase is integrated from the frequency, so theta1 stays continuous (and its rate jumps
only by the change of frequency) when the torque changes. One class, ``PhaseActuation``,
holds that phase for offline runs (a torque schedule) and for motor_driver (commands as
they arrive).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .jit import jit, uncompiled
from .parameters import ParameterError, Parameters

__all__ = [
    "MotorCurve",
    "TorqueSchedule",
    "PhaseActuation",
    "ActuationSample",
    "phase_sample",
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


@jit
def phase_segment(starts, t: float, left: bool = False) -> int:
    """Index of the phase segment in force at t: the last one starting at or before t
    (``left``: strictly before t, the limit from the left at a change); 0 before the first.
    ``starts`` increases (a list or an array; binary search)."""
    lo, hi = 0, len(starts)
    while lo < hi:
        mid = (lo + hi) // 2
        if starts[mid] < t or (not left and starts[mid] == t):
            lo = mid + 1
        else:
            hi = mid
    return lo - 1 if lo > 0 else 0


@jit
def phase_sample(amplitude: float, starts, phases, omegas, t: float, left: bool = False) -> ActuationSample:
    """Eq. 11 on a phase that is piecewise linear in time: (theta1, rate, accel) at t.

    Segment i starts at ``starts[i]`` [s] with phase ``phases[i]`` [rad] and runs at the
    angular frequency ``omegas[i]`` = 2 pi f [rad/s] (eq. 22) until the next start.
    """
    i = phase_segment(starts, t, left)
    omega = omegas[i]
    phase = phases[i] + omega * (t - starts[i])
    s, c = math.sin(phase), math.cos(phase)
    return amplitude * s, amplitude * omega * c, -amplitude * omega * omega * s


class PhaseActuation:
    """theta1(t) = A sin(phase(t)), phase' = 2 pi f (eqs. 11, 22): the tail actuation.

    The phase is a list of segments of constant angular frequency, continuous at every
    change, so theta1 never jumps and its rate jumps only by the change of frequency.
    ``sample(t)`` is exact (closed form per segment), so an integrator can ask for any
    sub-step time. Built from a torque schedule for offline runs (``from_parameters``), or
    grown segment by segment (``start``, ``change``, ``prune``) by motor_driver as torque
    commands arrive. Times in s, angles in rad.
    """

    def __init__(self, amplitude: float, segments: Sequence[tuple[float, float, float]] = ()):
        self.amplitude = float(amplitude)
        # Three parallel lists (start [s], phase at start [rad], omega [rad/s]): what
        # phase_sample reads, here and in compiled code (as arrays).
        self.starts: list[float] = [float(s[0]) for s in segments]
        self.phases: list[float] = [float(s[1]) for s in segments]
        self.omegas: list[float] = [float(s[2]) for s in segments]
        self._arrays = None

    @classmethod
    def from_schedule(cls, amplitude: float, curve: MotorCurve, schedule: TorqueSchedule) -> "PhaseActuation":
        """Phase 0 at t = 0, each torque of the schedule turned into a frequency by eq. 22."""
        act = cls(amplitude)
        act.start(schedule.times[0], 2.0 * math.pi * curve.frequency(schedule.torques[0]))
        for t, torque in zip(schedule.times[1:], schedule.torques[1:]):
            act.change(t, 2.0 * math.pi * curve.frequency(torque))
        return act

    @classmethod
    def from_parameters(cls, params: Parameters, schedule: TorqueSchedule | float) -> "PhaseActuation":
        if not isinstance(schedule, TorqueSchedule):
            schedule = TorqueSchedule.constant(float(schedule))
        return cls.from_schedule(params["motor.amplitude"], MotorCurve.from_parameters(params), schedule)

    @property
    def segments(self) -> list[tuple[float, float, float]]:
        """(start [s], phase at start [rad], omega [rad/s]) of each segment."""
        return list(zip(self.starts, self.phases, self.omegas))

    # ------------------------------------------------------------------ building
    def start(self, t: float, omega: float, phase: float = 0.0) -> None:
        """Forget every segment: from t on, angular frequency omega, starting at ``phase``."""
        self.starts, self.phases, self.omegas = [float(t)], [float(phase)], [float(omega)]
        self._arrays = None

    def change(self, t: float, omega: float) -> None:
        """New angular frequency from t on (segments from t on are dropped), phase continuous."""
        phase = self.phase(t)
        keep = _phase_segment(self.starts, t, left=True) + 1 if self.starts and self.starts[0] < t else 0
        del self.starts[keep:], self.phases[keep:], self.omegas[keep:]
        self.starts.append(float(t))
        self.phases.append(phase)
        self.omegas.append(float(omega))
        self._arrays = None

    def prune(self, before: float) -> None:
        """Forget segments that ended at or before ``before``."""
        drop = 0
        while drop + 1 < len(self.starts) and self.starts[drop + 1] <= before:
            drop += 1
        if drop:
            del self.starts[:drop], self.phases[:drop], self.omegas[:drop]
            self._arrays = None

    def clear(self) -> None:
        self.starts, self.phases, self.omegas = [], [], []
        self._arrays = None

    # ------------------------------------------------------------------ evaluation
    def arrays(self):
        """(starts, phases, omegas) as float arrays, for phase_sample in compiled code."""
        if self._arrays is None:
            import numpy as np

            self._arrays = (np.array(self.starts, dtype=float), np.array(self.phases, dtype=float),
                            np.array(self.omegas, dtype=float))
        return self._arrays

    @property
    def omega(self) -> float:
        """The angular frequency of the last segment [rad/s]."""
        return self.omegas[-1]

    def phase(self, t: float, left: bool = False) -> float:
        i = _phase_segment(self.starts, t, left)
        return self.phases[i] + self.omegas[i] * (t - self.starts[i])

    def frequency(self, t: float) -> float:
        """Tail-beat frequency [Hz] in force at t."""
        return self.omegas[_phase_segment(self.starts, t)] / (2.0 * math.pi)

    def sample(self, t: float, left: bool = False) -> ActuationSample:
        """(theta1, theta1_rate, theta1_accel) at time t [rad, rad/s, rad/s^2]; ``left``: the
        limit from before a segment start."""
        return _phase_sample(self.amplitude, self.starts, self.phases, self.omegas, t, left)

    __call__ = sample

    def _segment_array(self, t):
        import numpy as np

        starts, _, _ = self.arrays()
        return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, None)

    def sample_array(self, t):
        """sample() over an array of times: arrays (theta1, rate, accel)."""
        import numpy as np

        t = np.asarray(t, dtype=float)
        starts, phases, omegas = self.arrays()
        seg = self._segment_array(t)
        omega = omegas[seg]
        phase = phases[seg] + omega * (t - starts[seg])
        s, c = np.sin(phase), np.cos(phase)
        return self.amplitude * s, self.amplitude * omega * c, -self.amplitude * omega * omega * s

    def frequency_array(self, t):
        """frequency() over an array of times [Hz]."""
        import numpy as np

        return self.arrays()[2][self._segment_array(np.asarray(t, dtype=float))] / (2.0 * math.pi)


# The Python functions, on the lists (the compiled ones are for compiled code, on arrays).
_phase_sample = uncompiled(phase_sample)
_phase_segment = uncompiled(phase_segment)
