"""Swimming metrics of a trajectory, with the definitions stated (docs/analysis.md).

All quantities are in SI units (m, s, rad, Hz). With f the tail-beat frequency and
T = 1/f:

tail_beat_frequency
    dominant frequency of the fin angle (else the yaw, else the lateral displacement) over
    the second half of the record (or the given window): the peak of a Hann-windowed,
    zero-padded periodogram (or Welch's average), refined by a least-squares sinusoid fit.
cruising window
    the last ``periods`` (default 5) whole tail-beat periods of the record, or the last
    ``seconds``, or an explicit ``window=(t0, t1)``.
mean velocity, mean course
    the slope b of a least-squares fit x(t), y(t) = a + b t + (harmonics 1-3 of f) over the
    cruising window; for a periodic gait over whole periods this is the net displacement
    divided by the duration, but it is far less sensitive to tracking noise. The mean course
    is the direction of b; "forward" is along it, "lateral" perpendicular (positive left).
cruise_speed
    |b|, the mean speed along the mean course in the cruising window.
transient_time
    first time (from the start of the record) at which the period-averaged forward speed
    (s(t + T/2) - s(t - T/2)) / T, s = distance along the mean course, reaches 95 % of the
    cruise speed. ``None`` if it never does.
cruise_drift
    change of the period-averaged forward speed from the first to the last period of the
    cruising window, relative to the cruise speed; above 2 % a note says "not steady" (the
    record ends before the transient is over).
lateral_amplitude, yaw_amplitude, fin_amplitude
    half the peak-to-peak value per tail-beat period, averaged over the periods of the
    cruising window, after removing a least-squares linear trend (lateral: the displacement
    perpendicular to the mean course; yaw: about the mean heading, which may drift slowly;
    fin: about its mean). The trend is fitted together with harmonics 1-3 of f so that the
    oscillation does not tilt it. Tracking noise inflates peak-to-peak values: smooth noisy
    tracks first (the tank readers can). ``*_fundamental``: the amplitude of the component at f from a
    least-squares fit of mean + trend + sinusoid (robust to noise).
tail_amplitude, strouhal
    A_tail = peak-to-peak lateral excursion of the tail tip (perpendicular to the mean
    course, per period, averaged); St = f A_tail / U. ``None`` when the record has no tail
    tip (a pose-only tank CSV): no proxy is substituted.
turning records
    when the heading trend turns by more than 5 deg over the cruising window, the course is
    taken to turn with it (direction = the window's mean course + heading_drift (t - t_mid)):
    the speed is the distance along that course, the lateral and tail-tip displacements are
    across it (summed step by step), so the bend of the path is not read as a swing; a note
    says so.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .errors import MetricsError
from .trajectory import Trajectory, as_trajectory

__all__ = [
    "Metrics",
    "MetricsError",
    "compute_metrics",
    "dominant_frequency",
    "cruise_window",
    "oscillation_amplitude",
    "fundamental_amplitude",
    "period_averaged_speed",
    "DEFINITIONS",
    "UNITS",
]

DEFINITIONS = {
    "tail_beat_frequency": "dominant frequency of the fin angle (else yaw, else lateral displacement): "
    "periodogram peak refined by a least-squares sinusoid fit",
    "cruise_speed": "|slope| of a least-squares fit of position = line + tail-beat harmonics over the cruising "
    "window (last N whole tail-beat periods)",
    "transient_time": "first time from the record start at which the one-period moving average of the "
    "forward speed reaches 95 % of the cruise speed",
    "lateral_amplitude": "half peak-to-peak (per period, averaged) of the displacement perpendicular to the "
    "mean course, linear trend removed",
    "yaw_amplitude": "half peak-to-peak (per period, averaged) of yaw about the mean heading (linear trend removed)",
    "fin_amplitude": "half peak-to-peak (per period, averaged) of the fin angle about its mean",
    "tail_amplitude": "peak-to-peak (per period, averaged) lateral excursion of the tail tip",
    "strouhal": "St = f * A_tail / U",
    "body_lengths_per_second": "cruise speed / body length L",
    "stride_length": "distance per tail beat in body lengths: U / (f L)",
    "heading_drift": "slope of the yaw trend (fitted with the tail-beat harmonics) over the cruising window",
    "starts_mid_swim": "the record's first period-averaged forward speed is already >= 50 % of the cruise speed: "
    "it starts swimming, so its transient is not measured (null)",
    "spread": "standard deviation over the window's tail-beat periods of the per-period values "
    "(speed: distance along the course per period / T; Strouhal number: f A_k / U_k of each "
    "period k; body lengths per second and stride: the speed's over L and f L)",
}

UNITS = {
    "tail_beat_frequency": "Hz",
    "cruise_speed": "m/s",
    "transient_time": "s",
    "lateral_amplitude": "m",
    "lateral_amplitude_fundamental": "m",
    "yaw_amplitude": "rad",
    "yaw_amplitude_fundamental": "rad",
    "fin_amplitude": "rad",
    "fin_amplitude_fundamental": "rad",
    "tail_amplitude": "m",
    "strouhal": "",
    "mean_heading": "rad",
    "cruise_window_start": "s",
    "cruise_window_end": "s",
    "cruise_periods": "",
    "body_lengths_per_second": "1/s",
    "stride_length": "",
    "heading_drift": "rad/s",
    "cruise_speed_spread": "m/s",
    "yaw_amplitude_spread": "rad",
    "lateral_amplitude_spread": "m",
    "fin_amplitude_spread": "rad",
    "tail_amplitude_spread": "m",
    "strouhal_spread": "",
    "body_lengths_per_second_spread": "1/s",
    "stride_length_spread": "",
    "body_length": "m",
    "start_speed_fraction": "",
}

#: Where the period-averaged speed over the first whole period must be, as a fraction of the
#: cruise speed, for a record to count as starting mid-swim.
MID_SWIM_FRACTION = 0.5


@dataclass
class Metrics:
    tail_beat_frequency: float
    cruise_speed: float
    cruise_window_start: float
    cruise_window_end: float
    cruise_periods: float
    transient_time: float | None
    lateral_amplitude: float
    lateral_amplitude_fundamental: float
    yaw_amplitude: float
    yaw_amplitude_fundamental: float
    mean_heading: float
    fin_amplitude: float | None = None
    fin_amplitude_fundamental: float | None = None
    tail_amplitude: float | None = None
    strouhal: float | None = None
    cruise_drift: float | None = None
    frequency_signal: str = ""
    notes: dict[str, str] = field(default_factory=dict)
    heading_drift: float | None = None
    starts_mid_swim: bool = False
    start_speed_fraction: float | None = None
    body_length: float | None = None
    body_lengths_per_second: float | None = None
    stride_length: float | None = None
    cruise_speed_spread: float | None = None
    yaw_amplitude_spread: float | None = None
    lateral_amplitude_spread: float | None = None
    fin_amplitude_spread: float | None = None
    tail_amplitude_spread: float | None = None
    strouhal_spread: float | None = None
    body_lengths_per_second_spread: float | None = None
    stride_length_spread: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def quantities(self) -> dict[str, float | None]:
        """The comparable numbers (no bookkeeping fields)."""
        skip = {
            "cruise_window_start",
            "cruise_window_end",
            "cruise_periods",
            "frequency_signal",
            "notes",
            "cruise_drift",
            "starts_mid_swim",
            "start_speed_fraction",
            "body_length",
        }
        return {k: v for k, v in asdict(self).items() if k not in skip}


# --------------------------------------------------------------------------- signal tools
def _uniform(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    steps = np.diff(t)
    dt = float(np.median(steps))
    if np.allclose(steps, dt, rtol=1e-6, atol=1e-12):
        return t, values, dt
    grid = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    return grid, np.interp(grid, t, values), dt


def _sine_fit(t: np.ndarray, values: np.ndarray, freq: float) -> tuple[float, float]:
    """Least-squares fit of a + b t + c sin + d cos at ``freq``; (amplitude, residual SS)."""
    w = 2.0 * math.pi * freq
    tc = t - t.mean()
    design = np.column_stack([np.ones_like(tc), tc, np.sin(w * tc), np.cos(w * tc)])
    coef, *_ = np.linalg.lstsq(design, values, rcond=None)
    resid = values - design @ coef
    return float(math.hypot(coef[2], coef[3])), float(resid @ resid)


def dominant_frequency(
    t, values, method: str = "fft", fmin: float | None = None, fmax: float | None = None, refine: bool = True
) -> float:
    """Dominant frequency [Hz] of a signal (linear trend removed).

    ``fft``: Hann window, zero-padding x8, parabolic interpolation of the peak; ``welch``:
    scipy.signal.welch with segments of half the record. ``refine`` then minimises the
    residual of a sinusoid fit within one frequency bin of the peak.
    """
    from scipy.optimize import minimize_scalar
    from scipy.signal import detrend, welch

    t = np.asarray(t, float)
    values = np.asarray(values, float)
    if t.size < 8:
        raise MetricsError(f"{t.size} samples are too few to find a frequency")
    t, values, dt = _uniform(t, values)
    x = detrend(values, type="linear")
    if not np.any(np.abs(x) > 1e-15):
        raise MetricsError("the signal does not oscillate")
    duration = t[-1] - t[0]
    fs = 1.0 / dt
    low = fmin if fmin is not None else 1.5 / duration
    high = fmax if fmax is not None else 0.5 * fs
    if method == "welch":
        freqs, power = welch(x, fs=fs, nperseg=max(8, x.size // 2), nfft=8 * x.size, detrend="linear")
    elif method == "fft":
        n = 8 * x.size
        spec = np.abs(np.fft.rfft(x * np.hanning(x.size), n=n))
        power, freqs = spec**2, np.fft.rfftfreq(n, dt)
    else:
        raise MetricsError(f"unknown frequency method '{method}' (fft or welch)")
    band = (freqs >= low) & (freqs <= high)
    if not band.any():
        raise MetricsError(f"no frequency between {low:g} and {high:g} Hz in a record of {duration:g} s")
    idx = np.flatnonzero(band)
    k = int(idx[np.argmax(power[idx])])
    if k == idx[0] and k + 1 < power.size and power[k] >= power[k + 1]:
        # The largest power sits at the lowest frequency the record resolves: a trend, no beat.
        raise MetricsError(
            f"no oscillation resolved: the record ({duration:g} s) holds fewer than "
            "1.5 cycles of its dominant component"
        )
    f0 = float(freqs[k])
    if 0 < k < power.size - 1:
        a, b, c = np.log(power[k - 1 : k + 2] + 1e-300)
        denom = a - 2 * b + c
        if denom < 0:
            f0 += 0.5 * (a - c) / denom * (freqs[1] - freqs[0])
    if refine:
        half_bin = 1.0 / duration
        res = minimize_scalar(
            lambda f: _sine_fit(t, x, f)[1],
            bounds=(max(f0 - half_bin, 1e-6), f0 + half_bin),
            method="bounded",
            options={"xatol": 1e-7},
        )
        if res.success:
            f0 = float(res.x)
    return f0


def _trend_fit(
    t: np.ndarray, values: np.ndarray, frequency: float | None, harmonics: int = 3
) -> tuple[float, float, float]:
    """Least-squares a + b (t - tm) + sum_k (c_k sin + d_k cos)(k w (t - tm)); (a, b, tm).

    Fitting the tail-beat harmonics together with the line keeps an oscillation from tilting
    the trend (a plain linear fit of a sinusoid over whole periods has a non-zero slope).
    """
    tm = float(t.mean())
    tc = t - tm
    cols = [np.ones_like(tc), tc]
    if frequency:
        span = t[-1] - t[0]
        for k in range(1, harmonics + 1):
            if k * frequency * span < 0.75:
                break
            w = 2.0 * math.pi * k * frequency
            cols += [np.sin(w * tc), np.cos(w * tc)]
    design = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(design, values, rcond=None)
    return float(coef[0]), float(coef[1]), tm


def _detrend(t: np.ndarray, values: np.ndarray, frequency: float | None) -> np.ndarray:
    a, b, tm = _trend_fit(t, values, frequency)
    return values - (a + b * (t - tm))


def _period_spans(
    t: np.ndarray,
    values: np.ndarray,
    frequency: float,
    detrend: str,
    span: tuple[float, float] | None = None,
) -> np.ndarray:
    """Peak-to-peak value of each whole period, counted back from the end (last period first).

    ``span`` = (t0, t1): the window the samples were cut from. Its whole periods are counted
    from t1 back (the samples of a window rarely fall on its ends: counting from the first
    and last sample left one period out of every window).
    """
    if detrend == "linear":
        values = _detrend(t, values, frequency)
    elif detrend == "mean":
        values = values - values.mean()
    elif detrend != "none":
        raise MetricsError(f"unknown detrend '{detrend}'")
    period = 1.0 / frequency
    first, last = (float(t[0]), float(t[-1])) if span is None else (float(span[0]), float(span[1]))
    count = int(math.floor((last - first) / period + 1e-6))
    # Half a sample of slack at each end of a period: a window's first period starts between
    # two samples.
    slack = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    spans = []
    for i in range(count):
        lo, hi = last - (i + 1) * period - slack, last - i * period + slack
        sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        if sel.sum() >= 2:
            spans.append(values[sel].max() - values[sel].min())
    if count == 0:
        spans.append(values.max() - values.min())
    return np.array(spans)


def oscillation_amplitude(
    t,
    values,
    frequency: float,
    detrend: str = "linear",
    peak_to_peak: bool = False,
    span: tuple[float, float] | None = None,
) -> float:
    """Half peak-to-peak (or peak-to-peak) per whole period, averaged over the periods.

    The periods are counted back from the end of the window ``span`` (default: of the
    samples); if it is shorter than one period, the whole span is used. ``detrend``:
    ``linear``, ``mean`` or ``none``.
    """
    spans = _period_spans(np.asarray(t, float), np.asarray(values, float), frequency, detrend, span)
    ptp = float(np.mean(spans))
    return ptp if peak_to_peak else 0.5 * ptp


def per_period_amplitudes(
    t, values, frequency: float, detrend: str = "linear", span: tuple[float, float] | None = None
) -> np.ndarray:
    """Half peak-to-peak of each whole period of the window ``span`` (in time order), detrended."""
    t = np.asarray(t, float)
    first, last = (t[0], t[-1]) if span is None else span
    if (last - first) * frequency < 1.0 - 1e-6:
        return np.zeros(0)
    return 0.5 * _period_spans(t, np.asarray(values, float), frequency, detrend, span)[::-1]


def _spread(values: np.ndarray) -> float | None:
    return float(np.std(values, ddof=1)) if values.size >= 2 else None


def fundamental_amplitude(t, values, frequency: float) -> float:
    """Amplitude of the component at ``frequency`` (least squares with mean and linear trend)."""
    return _sine_fit(np.asarray(t, float), np.asarray(values, float), frequency)[0]


#: Heading change over the cruising window [rad] above which the record is measured as a turn.
TURN_LIMIT = math.radians(5.0)


def _turning_frame(t, x, y, course) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance along and offset across a course whose direction is ``course(t)`` [rad].

    Each step of the path is split into its components along and across the course at the
    step's midpoint and summed (s = sum e . dP, l = sum n . dP, both 0 at the first
    sample): for a constant course this is the projection on it; for a steady turn the bend
    of the mean path is not counted as lateral motion.
    """
    mid = 0.5 * (course[1:] + course[:-1])
    dx, dy = np.diff(x), np.diff(y)
    along = np.concatenate([[0.0], np.cumsum(dx * np.cos(mid) + dy * np.sin(mid))])
    across = np.concatenate([[0.0], np.cumsum(-dx * np.sin(mid) + dy * np.cos(mid))])
    return along, across, course


def cruise_window(
    traj: Trajectory,
    frequency: float,
    periods: float = 5,
    seconds: float | None = None,
    window: tuple[float, float] | None = None,
    min_periods: float | None = None,
) -> tuple[float, float]:
    """The cruising window (t0, t1) [s]; see the module docstring. Too short a record raises.

    With ``min_periods``, a record shorter than ``periods`` gets a window of as many whole
    periods as it holds, if that is at least ``min_periods``.
    """
    t_first, t_last = float(traj.t[0]), float(traj.t[-1])
    if window is not None:
        t0, t1 = float(window[0]), float(window[1])
        if not (t_first - 1e-9 <= t0 < t1 <= t_last + 1e-9):
            raise MetricsError(
                f"cruising window [{t0:g}, {t1:g}] s is not inside the record [{t_first:g}, {t_last:g}] s"
            )
        return t0, t1
    length = float(seconds) if seconds is not None else float(periods) / frequency
    if not length > 0:
        raise MetricsError(f"cruising window length must be positive, got {length!r} s")
    if length > traj.duration + 1e-9 and seconds is None and min_periods is not None:
        whole = math.floor(traj.duration * frequency + 1e-6)
        if whole >= min_periods:
            length = whole / frequency
    if length > traj.duration + 1e-9:
        what = f"{seconds:g} s" if seconds is not None else f"{periods:g} tail-beat periods ({length:.3g} s)"
        if min_periods is not None and seconds is None:
            what += f", or at least {min_periods:g}"
        raise MetricsError(f"the record ({traj.duration:.3g} s) is too short for a cruising window of {what}")
    return t_last - length, t_last


def period_averaged_speed(t, s, frequency: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, (s(t + T/2) - s(t - T/2)) / T) on the samples where both ends exist."""
    t = np.asarray(t, float)
    s = np.asarray(s, float)
    period = 1.0 / frequency
    inside = (t - period / 2 >= t[0] - 1e-12) & (t + period / 2 <= t[-1] + 1e-12)
    tc = t[inside]
    speed = (np.interp(tc + period / 2, t, s) - np.interp(tc - period / 2, t, s)) / period
    return tc, speed


# --------------------------------------------------------------------------- the metrics
def _find_frequency(traj: Trajectory, segments: list[np.ndarray], method: str) -> tuple[float, str]:
    """The tail-beat frequency from the first segment and signal that gives one."""
    t = traj.t
    errors = []
    for seg in segments:
        if seg.sum() < 8:
            errors.append(f"{int(seg.sum())} samples")
            continue
        candidates = []
        if traj.has_fin:
            candidates.append(("fin_angle", traj.fin_angle[seg]))
        else:
            candidates.append(("yaw", traj.yaw[seg]))
            dx, dy = traj.x[seg] - traj.x[seg][0], traj.y[seg] - traj.y[seg][0]
            norm = math.hypot(dx[-1], dy[-1])
            nvec = (-dy[-1] / norm, dx[-1] / norm) if norm > 0 else (0.0, 1.0)
            candidates.append(("lateral", dx * nvec[0] + dy * nvec[1]))
        for name, signal in candidates:
            try:
                return dominant_frequency(t[seg], signal, method=method), name
            except MetricsError as err:
                errors.append(f"{name}: {err}")
    raise MetricsError(
        f"no tail-beat frequency found in the record ({traj.duration:.3g} s; too short or "
        f"not oscillating): {errors[-1]}"
    )


def compute_metrics(
    traj_or_result,
    periods: float = 5,
    seconds: float | None = None,
    window: tuple[float, float] | None = None,
    frequency: float | None = None,
    frequency_method: str = "fft",
    transient_fraction: float = 0.95,
    body_length: float | None = None,
    min_periods: float | None = None,
) -> Metrics:
    """All the metrics of a trajectory (or SimResult); definitions in the module docstring.

    ``body_length`` [m] gives body lengths per second and the stride length in body lengths.
    ``min_periods``: a record shorter than ``periods`` is measured over as many whole periods
    as it holds, if at least that many (a note says so).
    """
    traj = as_trajectory(traj_or_result)
    notes: dict[str, str] = {}
    t = traj.t
    # 1. Frequency from the second half of the record (or the given window).
    auto_frequency = frequency is None
    segments = []
    if frequency is None:
        if window is not None:
            segments = [(t >= window[0]) & (t <= window[1])]
        elif seconds is not None:
            segments = [t >= t[-1] - seconds]
        else:
            segments = [t >= t[0] + 0.5 * traj.duration, np.ones_like(t, dtype=bool)]
        frequency, freq_signal = _find_frequency(traj, segments, frequency_method)
    else:
        freq_signal = "given"
    if not (frequency > 0 and math.isfinite(frequency)):
        raise MetricsError(f"tail-beat frequency must be positive, got {frequency!r}")

    # 2. Cruising window and mean course.
    t0, t1 = cruise_window(
        traj, frequency, periods=periods, seconds=seconds, window=window, min_periods=min_periods
    )
    if window is None and seconds is None and (t1 - t0) * frequency < periods - 1e-6:
        notes["window"] = (
            f"the record holds {round((t1 - t0) * frequency)} whole tail-beat periods, fewer than "
            f"the {periods:g} asked: the cruising window is all of them"
        )
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    if sel.sum() < 4:
        raise MetricsError(f"the cruising window [{t0:g}, {t1:g}] s holds only {int(sel.sum())} samples")
    tw = t[sel]
    _, vx, _ = _trend_fit(tw, traj.x[sel], frequency)
    _, vy, _ = _trend_fit(tw, traj.y[sel], frequency)
    x0, y0 = np.interp(t0, t, traj.x), np.interp(t0, t, traj.y)
    cruise_speed = float(math.hypot(vx, vy))
    if cruise_speed > 0:
        u = np.array([vx, vy]) / cruise_speed
    else:
        heading = float(np.mean(traj.yaw[sel]))
        u = np.array([math.cos(heading), math.sin(heading)])
        notes["course"] = "no net motion: course taken along the mean heading"
    n = np.array([-u[1], u[0]])
    mean_heading = math.atan2(u[1], u[0])
    yaw = np.unwrap(traj.yaw)[sel]
    _, heading_drift, yaw_tm = _trend_fit(tw, yaw, frequency)
    turn = None
    if cruise_speed > 0 and abs(heading_drift) * (t1 - t0) > TURN_LIMIT:
        # A turning fish: a straight course would put the bend of its path into the lateral
        # and tail amplitudes (and the chord under the speed). Measure along and across a
        # course that turns at the heading drift instead.
        course = mean_heading + heading_drift * (t - yaw_tm)
        turn = _turning_frame(t, traj.x, traj.y, course)
        s_arc = turn[0]
        _, cruise_speed, _ = _trend_fit(tw, s_arc[sel], frequency)
        cruise_speed = abs(float(cruise_speed))
        notes["turning"] = (
            f"the heading turns by {math.degrees(heading_drift * (t1 - t0)):+.0f} deg over the "
            f"cruising window ({math.degrees(heading_drift):+.2f} deg/s): speed, lateral and "
            "tail amplitudes are measured along and across that turning course"
        )

    # 3. Amplitudes in the window.
    if turn is None:
        lateral = (traj.x[sel] - x0) * n[0] + (traj.y[sel] - y0) * n[1]
    else:
        lateral = turn[1][sel]
    span = (t0, t1)
    lat_amp = oscillation_amplitude(tw, lateral, frequency, span=span)
    lat_fund = fundamental_amplitude(tw, lateral, frequency)
    yaw_amp = oscillation_amplitude(tw, yaw, frequency, span=span)
    yaw_fund = fundamental_amplitude(tw, yaw, frequency)
    yaw_spread = _spread(per_period_amplitudes(tw, yaw, frequency, span=span))
    lat_spread = _spread(per_period_amplitudes(tw, lateral, frequency, span=span))
    fin_spread = None
    fin_amp = fin_fund = None
    if traj.has_fin:
        fin_amp = oscillation_amplitude(tw, traj.fin_angle[sel], frequency, detrend="mean", span=span)
        fin_fund = fundamental_amplitude(tw, traj.fin_angle[sel], frequency)
        fin_spread = _spread(
            per_period_amplitudes(tw, traj.fin_angle[sel], frequency, detrend="mean", span=span)
        )
    tail_amp = strouhal = None
    tail_periods = np.zeros(0)
    if traj.has_tail:
        if turn is None:
            tail_lat = (traj.tail_x[sel] - x0) * n[0] + (traj.tail_y[sel] - y0) * n[1]
        else:
            cw = turn[2][sel]
            tail_lat = (
                lateral
                + (traj.tail_x[sel] - traj.x[sel]) * -np.sin(cw)
                + (traj.tail_y[sel] - traj.y[sel]) * np.cos(cw)
            )
        tail_amp = oscillation_amplitude(tw, tail_lat, frequency, peak_to_peak=True, span=span)
        strouhal = frequency * tail_amp / cruise_speed if cruise_speed > 0 else None
        tail_periods = 2.0 * per_period_amplitudes(tw, tail_lat, frequency, span=span)
    else:
        notes["strouhal"] = "no tail-tip data in this record: Strouhal number not computed"

    # 4. Transient: the period-averaged forward speed along the mean course.
    s_all = (traj.x - traj.x[0]) * u[0] + (traj.y - traj.y[0]) * u[1] if turn is None else turn[0]
    tc, vbar = period_averaged_speed(t, s_all, frequency)
    transient = None
    start_fraction = None
    mid_swim = False
    if cruise_speed > 0 and tc.size:
        start_fraction = float(vbar[0] / cruise_speed)
        mid_swim = start_fraction >= MID_SWIM_FRACTION
    if mid_swim:
        notes["transient_time"] = (
            f"the record starts mid-swim (its first period-averaged speed is "
            f"{100 * start_fraction:.0f} % of the cruise speed): transient not measured"
        )
    elif cruise_speed > 0 and tc.size:
        reached = np.flatnonzero(vbar >= transient_fraction * cruise_speed)
        if reached.size:
            i = int(reached[0])
            if i == 0:
                tx = tc[0]
            else:
                v0, v1 = vbar[i - 1], vbar[i]
                target = transient_fraction * cruise_speed
                tx = tc[i - 1] + (target - v0) / (v1 - v0) * (tc[i] - tc[i - 1])
            transient = float(tx - t[0])
        else:
            notes["transient_time"] = "the period-averaged speed never reached 95 % of the cruise speed"
    drift = None
    if cruise_speed > 0:
        period = 1.0 / frequency
        inside = (tc >= t0 + period / 2 - 1e-9) & (tc <= t1 - period / 2 + 1e-9)
        if inside.sum() >= 2:
            drift = float((vbar[inside][-1] - vbar[inside][0]) / cruise_speed)
            if abs(drift) > 0.02:
                notes["cruise"] = (
                    f"not steady: the period-averaged speed changes by {100 * drift:+.1f} % "
                    "of the cruise speed across the cruising window"
                )

    # Per-period speeds: distance along the course over each whole period of the window.
    period = 1.0 / frequency
    count = int(math.floor((t1 - t0) * frequency + 1e-6))
    ends = t1 - period * np.arange(count + 1)[::-1]
    s_w = np.interp(ends, t, s_all)
    period_speeds = np.diff(s_w) / period
    speed_spread = _spread(period_speeds) if count >= 2 else None
    # The Strouhal number of each period: its tail-tip excursion over its own speed (the
    # amplitudes and the speeds are of the same whole periods, counted back from the window's end).
    strouhal_spread = None
    if count >= 2 and tail_periods.size == period_speeds.size and np.all(np.abs(period_speeds) > 0):
        strouhal_spread = _spread(frequency * tail_periods / np.abs(period_speeds))
    blps = stride = blps_spread = stride_spread = None
    if body_length is not None:
        if not (body_length > 0 and math.isfinite(body_length)):
            raise MetricsError(f"body length must be positive, got {body_length!r}")
        blps = cruise_speed / body_length
        stride = cruise_speed / (frequency * body_length)
        if speed_spread is not None:
            blps_spread = speed_spread / body_length
            stride_spread = speed_spread / (frequency * body_length)

    if mid_swim and auto_frequency and window is None and seconds is None and segments[0].sum() < t.size:
        # A clip cut mid-swim has no transient to skip: the whole clip measures the frequency
        # (a 6 s clip: within 0.06 %, its second half within 0.2 %).
        try:
            whole, signal = _find_frequency(traj, [np.ones_like(t, dtype=bool)], frequency_method)
        except MetricsError:
            whole = None
        if whole is not None:
            again = compute_metrics(
                traj,
                periods=periods,
                frequency=whole,
                transient_fraction=transient_fraction,
                body_length=body_length,
                min_periods=min_periods,
            )
            if again.starts_mid_swim:
                again.frequency_signal = f"{signal} (whole record: the record starts mid-swim)"
                return again
    return Metrics(
        heading_drift=float(heading_drift),
        starts_mid_swim=bool(mid_swim),
        start_speed_fraction=start_fraction,
        body_length=body_length,
        body_lengths_per_second=blps,
        stride_length=stride,
        cruise_speed_spread=speed_spread,
        yaw_amplitude_spread=yaw_spread,
        lateral_amplitude_spread=lat_spread,
        fin_amplitude_spread=fin_spread,
        tail_amplitude_spread=_spread(tail_periods) if tail_periods.size else None,
        strouhal_spread=strouhal_spread,
        body_lengths_per_second_spread=blps_spread,
        stride_length_spread=stride_spread,
        tail_beat_frequency=float(frequency),
        cruise_speed=float(cruise_speed),
        cruise_window_start=float(t0),
        cruise_window_end=float(t1),
        cruise_periods=float((t1 - t0) * frequency),
        transient_time=transient,
        lateral_amplitude=lat_amp,
        lateral_amplitude_fundamental=lat_fund,
        yaw_amplitude=yaw_amp,
        yaw_amplitude_fundamental=yaw_fund,
        mean_heading=mean_heading,
        fin_amplitude=fin_amp,
        fin_amplitude_fundamental=fin_fund,
        tail_amplitude=tail_amp,
        strouhal=strouhal,
        cruise_drift=drift,
        frequency_signal=freq_signal,
        notes=notes,
    )
