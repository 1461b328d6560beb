"""The settling rule: model runs compared with, or fitted to, steady (cruising) data.

A tank trial cut mid-swim, a summary's cruise speed and a sweep's cruising table are all
figures of the robot's limit cycle. A model run compared with them must be on its limit
cycle too, or the comparison (or the fit) matches the end of the transient: the
``calibrated`` profile is 35 % slow at 0.5 Hz after 40 s. One rule for ``compare``,
``fit`` (its start, every run of the search and its solution), ``sweep`` and the batch:

* a run is **settled** when its period-averaged forward speed changes by at most
  ``STEADY_DRIFT`` (0.2 %) of the cruise speed from the first to the last period of the
  compared window (``Metrics.cruise_drift``);
* without ``--duration`` the run starts at the scenario's duration (at least 30 s) plus the
  window and is doubled until it is settled, up to ``MAX_MODEL_DURATION`` (480 s);
* with ``--duration`` the run lasts that long, and is refused when it is not settled;
  a run still drifting at 480 s is refused too. Both messages name ``--duration``.
"""

from __future__ import annotations

import math

from .errors import AnalysisError, MetricsError

__all__ = [
    "STEADY_DRIFT",
    "MAX_MODEL_DURATION",
    "NotSettledError",
    "run_drift",
    "settled_run",
    "start_duration",
    "unsettled_message",
]

#: A run is on its limit cycle when its period-averaged speed changes by at most this
#: fraction across the compared periods.
STEADY_DRIFT = 0.002
#: Longest run the automatic doubling makes [s]; ``--duration`` may ask for more.
MAX_MODEL_DURATION = 480.0


class NotSettledError(AnalysisError):
    """The model run is not on its limit cycle (the message names --duration)."""


def start_duration(params, frequency: float, periods: float) -> float:
    """The first run's length: the scenario's duration (at least 30 s) plus the window."""
    return max(float(params["scenario.duration"]), 30.0) + float(periods) / float(frequency)


def run_drift(result, frequency: float | None, periods: float) -> float | None:
    """The cruise drift (relative change of the period-averaged speed) over a run's last periods
    (``frequency`` None: the motor's, from the run)."""
    import numpy as np

    from .metrics import compute_metrics
    from .trajectory import from_sim_result

    if frequency is None:
        frequency = float(np.median(result.frequency))
    if not frequency > 0:
        return None
    try:
        return compute_metrics(
            from_sim_result(result, with_tail=False), periods=periods, frequency=frequency
        ).cruise_drift
    except MetricsError:
        return None


def is_settled(drift: float | None) -> bool:
    return drift is not None and math.isfinite(drift) and abs(drift) <= STEADY_DRIFT


def unsettled_message(
    what: str, duration: float, drift: float | None, periods: float, given: bool, option: str = "--duration"
) -> str:
    """One line: ``what`` is not settled after ``duration`` s; the ``option`` that runs it longer."""
    change = "cannot be measured" if drift is None else f"changes by {100 * drift:+.2f} %"
    head = (
        f"{what} is not on its limit cycle after {duration:g} s: its period-averaged speed "
        f"{change} over the last {periods:g} periods (settled: within {100 * STEADY_DRIFT:g} %)"
    )
    if given:
        return head + f"; give a longer {option} (e.g. {option} {2 * duration:g})"
    return head + f"; give {option} S above {duration:g} s to run it longer"


def settled_run(
    params,
    frequency: float,
    periods: float,
    duration: float | None = None,
    torque: float | None = None,
    output_rate: float = 50.0,
    what: str = "the model run",
):
    """Simulate ``params`` until its last ``periods`` are on the limit cycle.

    ``torque`` defaults to eq. 22 inverted at ``frequency``. Returns (SimResult, duration,
    drift). Raises :class:`NotSettledError` (naming ``--duration``) when a given ``duration``
    is not settled or when 480 s are not enough.
    """
    from ucika_ros.model import MotorCurve, simulate

    if torque is None:
        try:
            torque = MotorCurve.from_parameters(params).torque_for_frequency(float(frequency))
        except ValueError as err:
            raise AnalysisError(
                f"the tail-beat frequency {frequency:.4g} Hz cannot be driven by this model's motor "
                f"(eq. 22): {err}"
            ) from None
    given = duration is not None
    duration = float(duration) if given else start_duration(params, frequency, periods)
    while True:
        result = simulate(params, duration=duration, torque=float(torque), output_rate=output_rate)
        drift = run_drift(result, frequency, periods)
        if is_settled(drift):
            return result, duration, drift
        if given or duration >= MAX_MODEL_DURATION:
            raise NotSettledError(unsettled_message(what, duration, drift, periods, given))
        duration = min(2.0 * duration, MAX_MODEL_DURATION)
