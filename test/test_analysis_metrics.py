"""Metrics on synthetic signals with known answers (ucika_ros.analysis.metrics)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ucika_ros.analysis.errors import MetricsError
from ucika_ros.analysis.metrics import (
    compute_metrics,
    cruise_window,
    dominant_frequency,
    fundamental_amplitude,
    oscillation_amplitude,
    period_averaged_speed,
)
from ucika_ros.analysis.synthetic import clip, expected_transient_time, synthetic_trajectory
from ucika_ros.analysis.trajectory import Trajectory


def test_dominant_frequency_of_a_sinusoid_is_exact():
    t = np.arange(0, 10, 0.01)
    for f in (0.37, 1.0, 1.5, 2.3):
        assert dominant_frequency(t, 0.2 * np.sin(2 * math.pi * f * t + 0.4)) == pytest.approx(f, abs=1e-5)


def test_dominant_frequency_with_noise_trend_and_harmonic():
    rng = np.random.default_rng(1)
    t = np.arange(0, 20, 0.02)
    v = 0.1 * np.sin(2 * math.pi * 1.2 * t) + 0.03 * np.sin(2 * math.pi * 2.4 * t) + 0.05 * t
    v += rng.normal(0, 0.05, t.size)
    assert dominant_frequency(t, v) == pytest.approx(1.2, abs=2e-3)
    assert dominant_frequency(t, v, method="welch") == pytest.approx(1.2, abs=5e-3)


def test_dominant_frequency_of_a_ramp_is_an_error():
    t = np.arange(0, 5, 0.01)
    with pytest.raises(MetricsError):
        dominant_frequency(t, 0.3 * t)
    with pytest.raises(MetricsError):
        dominant_frequency(t, np.zeros_like(t))


def test_amplitudes_of_a_sinusoid_on_a_ramp():
    t = np.arange(0, 5.0 + 1e-9, 0.01)
    v = 0.07 * np.sin(2 * math.pi * t + 0.2) + 0.4 * t + 1.0
    assert oscillation_amplitude(t, v, 1.0) == pytest.approx(0.07, rel=2e-3)
    assert oscillation_amplitude(t, v, 1.0, peak_to_peak=True) == pytest.approx(0.14, rel=2e-3)
    assert fundamental_amplitude(t, v, 1.0) == pytest.approx(0.07, rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(amp=st.floats(0.001, 1.0), freq=st.floats(0.5, 3.0), phase=st.floats(0, 6.28), slope=st.floats(-1, 1))
def test_fundamental_amplitude_property(amp, freq, phase, slope):
    t = np.arange(0, 6 / freq, 0.005)
    v = amp * np.sin(2 * math.pi * freq * t + phase) + slope * t
    assert fundamental_amplitude(t, v, freq) == pytest.approx(amp, rel=1e-6, abs=1e-9)
    assert oscillation_amplitude(t, v, freq) == pytest.approx(amp, rel=0.01)


def test_period_averaged_speed_of_a_ramp_with_oscillation():
    t = np.arange(0, 10, 0.01)
    s = 0.3 * t + 0.05 * np.sin(2 * math.pi * 2 * t)  # oscillation at 2 f averages out
    tc, v = period_averaged_speed(t, s, 1.0)
    assert tc[0] == pytest.approx(0.5) and tc[-1] == pytest.approx(9.49, abs=0.011)
    assert np.allclose(v, 0.3, atol=1e-9)


def test_cruise_window_definitions():
    tr = synthetic_trajectory(duration=20)
    assert cruise_window(tr, 1.0) == pytest.approx((15.0, 20.0))
    assert cruise_window(tr, 2.0, periods=4) == pytest.approx((18.0, 20.0))
    assert cruise_window(tr, 1.0, seconds=3) == pytest.approx((17.0, 20.0))
    assert cruise_window(tr, 1.0, window=(2, 8)) == (2.0, 8.0)
    with pytest.raises(MetricsError, match="too short"):
        cruise_window(tr, 0.2)  # 5 periods of 5 s > 20 s
    with pytest.raises(MetricsError, match="not inside"):
        cruise_window(tr, 1.0, window=(15, 25))


def test_all_metrics_on_a_clean_synthetic_trial():
    tr = synthetic_trajectory(
        duration=60,
        speed=0.29,
        frequency=1.0,
        tau=5.0,
        lateral=0.025,
        yaw=math.radians(5.56),
        fin=math.radians(18.7),
        tail=0.12,
        heading=0.0,
    )
    m = compute_metrics(tr)
    assert m.frequency_signal == "fin_angle"
    assert m.tail_beat_frequency == pytest.approx(1.0, abs=1e-6)
    assert (m.cruise_window_start, m.cruise_window_end) == pytest.approx((55.0, 60.0), abs=1e-4)
    assert m.cruise_speed == pytest.approx(0.29, rel=1e-4)
    assert m.transient_time == pytest.approx(expected_transient_time(5.0, 1.0), abs=0.02)
    assert m.lateral_amplitude == pytest.approx(0.025, rel=1e-3)
    assert m.lateral_amplitude_fundamental == pytest.approx(0.025, rel=1e-6)
    assert m.yaw_amplitude == pytest.approx(math.radians(5.56), rel=1e-3)
    assert m.fin_amplitude == pytest.approx(math.radians(18.7), rel=1e-3)
    assert m.tail_amplitude == pytest.approx(0.12, rel=1e-3)
    assert m.strouhal == pytest.approx(1.0 * 0.12 / 0.29, rel=2e-3)
    assert m.mean_heading == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("heading", [0.0, 0.9, -2.5, 3.1])
def test_metrics_do_not_depend_on_the_course_direction(heading):
    ref = compute_metrics(synthetic_trajectory(duration=40, heading=0.0))
    m = compute_metrics(synthetic_trajectory(duration=40, heading=heading))
    assert m.mean_heading == pytest.approx(heading, abs=1e-6)
    for key in ("cruise_speed", "lateral_amplitude", "yaw_amplitude", "tail_amplitude", "transient_time"):
        assert getattr(m, key) == pytest.approx(getattr(ref, key), rel=1e-6, abs=1e-9), key


def test_metrics_with_noise_stay_close_with_the_fundamental():
    tr = synthetic_trajectory(duration=60, noise=0.002, heading=0.4, seed=3)
    m = compute_metrics(tr)
    assert m.tail_beat_frequency == pytest.approx(1.0, abs=2e-3)
    assert m.cruise_speed == pytest.approx(0.29, abs=1e-3)
    assert m.lateral_amplitude_fundamental == pytest.approx(0.02, abs=1e-3)
    assert m.yaw_amplitude_fundamental == pytest.approx(0.1, abs=3e-3)


def test_frequency_from_yaw_when_there_is_no_fin_and_no_strouhal_without_tail():
    tr = synthetic_trajectory(duration=30, frequency=1.4, fin=None, tail=None)
    m = compute_metrics(tr)
    assert m.frequency_signal == "yaw"
    assert m.tail_beat_frequency == pytest.approx(1.4, abs=1e-5)
    assert m.fin_amplitude is None and m.tail_amplitude is None and m.strouhal is None
    assert "strouhal" in m.notes


def test_frequency_from_lateral_motion_when_yaw_is_still():
    tr = synthetic_trajectory(duration=30, frequency=0.8, fin=None, tail=None, yaw=0.0)
    m = compute_metrics(tr)
    assert m.frequency_signal == "lateral"
    assert m.tail_beat_frequency == pytest.approx(0.8, abs=1e-4)


def test_a_record_that_ends_before_cruising_is_flagged():
    # Still accelerating at the end: tau = 40 s in a 20 s record.
    m = compute_metrics(synthetic_trajectory(duration=20, tau=40.0))
    assert m.cruise_drift > 0.02 and "not steady" in m.notes["cruise"]
    steady = compute_metrics(synthetic_trajectory(duration=60, tau=5.0))
    assert abs(steady.cruise_drift) < 1e-3 and "cruise" not in steady.notes


def test_too_short_a_record_for_the_cruising_window():
    tr = synthetic_trajectory(duration=3.0)
    with pytest.raises(MetricsError, match="too short"):
        compute_metrics(tr, periods=5, frequency=1.0)


def test_a_robot_at_rest_has_zero_speed():
    t = np.arange(0, 10, 0.01)
    tr = Trajectory(
        t=t, x=np.zeros_like(t), y=0.01 * np.sin(2 * math.pi * t), yaw=0.05 * np.sin(2 * math.pi * t)
    )
    m = compute_metrics(tr)
    assert m.cruise_speed == pytest.approx(0.0, abs=1e-9)
    assert m.yaw_amplitude == pytest.approx(0.05, rel=1e-3)


@settings(max_examples=15, deadline=None)
@given(dx=st.floats(-5, 5), dy=st.floats(-5, 5), psi=st.floats(-3.1, 3.1), dt=st.floats(-100, 100))
def test_metrics_are_invariant_under_a_rigid_motion_and_a_clock_shift(dx, dy, psi, dt):
    ref = synthetic_trajectory(duration=25, rate=50)
    c, s = math.cos(psi), math.sin(psi)
    moved = Trajectory(
        t=ref.t + dt,
        x=dx + c * ref.x - s * ref.y,
        y=dy + s * ref.x + c * ref.y,
        yaw=ref.yaw + psi,
        fin_angle=ref.fin_angle,
        tail_x=dx + c * ref.tail_x - s * ref.tail_y,
        tail_y=dy + s * ref.tail_x + c * ref.tail_y,
    )
    a, b = compute_metrics(ref), compute_metrics(moved)
    for key in (
        "tail_beat_frequency",
        "cruise_speed",
        "transient_time",
        "lateral_amplitude",
        "yaw_amplitude",
        "fin_amplitude",
        "tail_amplitude",
        "strouhal",
    ):
        assert getattr(b, key) == pytest.approx(getattr(a, key), rel=1e-6, abs=1e-9), key
    back = moved.to_start_frame(heading=psi)
    assert np.allclose(back.x, ref.x, atol=1e-9) and np.allclose(back.y, ref.y, atol=1e-9)


def test_a_turning_fish_is_measured_along_its_turning_course():
    """A fish swimming a 1.5 m radius arc (11.5 deg/s at 0.3 m/s) while its body swings: the
    bend of the path is not a lateral amplitude, and the speed is along the arc, not the chord."""
    from ucika_ros.analysis.trajectory import Trajectory

    speed, radius, f, lateral, yaw = 0.3, 1.5, 1.3, 0.004, 0.045
    t = np.arange(0, 7.0, 1 / 60)
    w = 2 * np.pi * f
    arc = speed * t
    p = lateral * np.sin(w * t)
    theta = arc / radius
    x, y = (radius - p) * np.sin(theta), radius - (radius - p) * np.cos(theta)
    tail = -0.4  # tail tip 0.4 m behind along the arc, beating 0.12 m peak to peak
    theta_g = (arc + tail) / radius
    pg = 0.06 * np.sin(w * t + 0.7)
    traj = Trajectory(
        t=t,
        x=x,
        y=y,
        yaw=theta + yaw * np.sin(w * t + 0.3),
        source="arc",
        tail_x=(radius - pg) * np.sin(theta_g),
        tail_y=radius - (radius - pg) * np.cos(theta_g),
    )
    m = compute_metrics(traj)
    assert m.heading_drift == pytest.approx(speed / radius, rel=0.01)
    assert m.cruise_speed == pytest.approx(speed, rel=0.01)
    assert m.lateral_amplitude == pytest.approx(lateral, rel=0.03)
    assert m.yaw_amplitude == pytest.approx(yaw, rel=0.02)
    # The tip beats about its own arc, 0.4 m back: seen from the course at M it is tilted by 0.27 rad.
    assert m.tail_amplitude == pytest.approx(0.12, rel=0.06)
    assert "turning" in m.notes
    assert "turning" not in compute_metrics(synthetic_trajectory(duration=20)).notes


def test_a_mid_swim_clip_measures_its_frequency_over_the_whole_clip():
    """The second half of a record is for skipping a transient; a clip cut mid-swim has none,
    and its frequency from 3 s instead of 6 s was 0.25 % off (RMS over 8 noisy clips), which a
    steady-state fit turns into a 0.5 % drag error."""
    errors = []
    for seed in range(8):
        full = synthetic_trajectory(
            duration=50, rate=50, frequency=1.3, tau=5.0, fin=None, tail=None, noise=0.001, seed=seed
        )
        m = compute_metrics(clip(full, 40.0 + 0.37 * seed, 46.2 + 0.37 * seed), min_periods=2)
        assert m.starts_mid_swim and "whole record" in m.frequency_signal
        errors.append(m.tail_beat_frequency / 1.3 - 1.0)
    assert math.sqrt(np.mean(np.square(errors))) < 1e-3
    # A record from rest still takes its frequency from the second half.
    assert (
        "whole record" not in compute_metrics(synthetic_trajectory(duration=20, noise=0.001)).frequency_signal
    )


def test_amplitudes_count_every_whole_period_of_the_window():
    """A clip whose per-period amplitudes differ: the window's 5 periods all count (the
    window's first sample falls after its start, which used to leave the first period out)."""
    import math as _m

    from ucika_ros.analysis.metrics import compute_metrics
    from ucika_ros.analysis.trajectory import Trajectory

    f, rate, end = 0.75, 50.0, 20.0
    period = 1.0 / f
    t = np.arange(0.0, end + 1e-9, 1.0 / rate)
    k = np.floor((end - t) / period + 1e-9).astype(int)  # period index counted back from the end
    amps = 0.2 + 0.05 * k  # 0.2 in the last period, 0.4 five periods back
    phase = 2 * _m.pi * f * (t - end)
    fin = amps * np.sin(phase)
    traj = Trajectory(
        t=t,
        x=0.2 * t,
        y=0.1 * amps * np.sin(phase),
        yaw=0.25 * amps * np.sin(phase),
        fin_angle=fin,
        tail_x=0.2 * t - 0.4,
        tail_y=amps * np.sin(phase),
    )
    m = compute_metrics(traj, periods=5, frequency=f)
    truth = float(np.mean(0.2 + 0.05 * np.arange(5)))  # 0.3
    assert m.cruise_periods == pytest.approx(5.0)
    assert m.fin_amplitude == pytest.approx(truth, rel=2e-3)
    assert m.yaw_amplitude == pytest.approx(0.25 * truth, rel=2e-3)
    assert m.lateral_amplitude == pytest.approx(0.1 * truth, rel=1e-2)
    assert m.tail_amplitude == pytest.approx(2 * truth, rel=1e-2)
    assert m.fin_amplitude_spread == pytest.approx(np.std(0.2 + 0.05 * np.arange(5), ddof=1), rel=1e-2)


def test_the_strouhal_number_has_a_per_period_spread():
    """St of each period, f A_k / U_k (its own tail-tip excursion over its own speed): the
    spread of those, and body lengths per second and stride from the per-period speeds."""
    import math as _m

    from ucika_ros.analysis.metrics import compute_metrics
    from ucika_ros.analysis.trajectory import Trajectory

    f, rate, end = 0.75, 200.0, 20.0
    period = 1.0 / f
    t = np.arange(0.0, end + 1e-9, 1.0 / rate)
    k = np.clip(np.floor((end - t) / period + 1e-9).astype(int), 0, 4)  # counted back from the end
    amps = 0.05 + 0.01 * k  # tail-tip half excursion per period [m]
    speeds = 0.25 - 0.02 * k  # speed per period [m/s]
    x = np.concatenate([[0.0], np.cumsum(speeds[1:]) / rate])
    phase = 2 * _m.pi * f * (t - end)
    traj = Trajectory(
        t=t, x=x, y=np.zeros_like(t), yaw=0.01 * np.sin(phase), tail_x=x - 0.4, tail_y=amps * np.sin(phase)
    )
    m = compute_metrics(traj, periods=5, frequency=f, body_length=0.5)
    a_k, u_k = 0.05 + 0.01 * np.arange(5), 0.25 - 0.02 * np.arange(5)
    assert m.strouhal_spread == pytest.approx(np.std(f * 2 * a_k / u_k, ddof=1), rel=2e-2)
    assert m.tail_amplitude_spread == pytest.approx(np.std(2 * a_k, ddof=1), rel=2e-2)
    assert m.cruise_speed_spread == pytest.approx(np.std(u_k, ddof=1), rel=2e-2)
    assert m.body_lengths_per_second_spread == pytest.approx(m.cruise_speed_spread / 0.5)
    assert m.stride_length_spread == pytest.approx(m.cruise_speed_spread / (f * 0.5))
    # Two periods: a spread; one period: none (never a zero that looks measured).
    assert compute_metrics(traj, periods=2, frequency=f).strouhal_spread is not None
    assert compute_metrics(traj, periods=1, frequency=f, min_periods=1).strouhal_spread is None


def test_phase_averaged_cycles_take_every_whole_period_of_the_window():
    """A 5-period window that starts between zero crossings gives 5 cycles (not 4), each the
    period it comes from: the per-cycle fin amplitudes are the per-period ones, in time order."""
    import math as _m

    from ucika_ros.analysis.cycles import phase_cycles
    from ucika_ros.analysis.trajectory import Trajectory

    f, rate, end = 0.75, 200.0, 20.0
    period = 1.0 / f
    t = np.arange(0.0, end + 1e-9, 1.0 / rate)
    k = np.clip(np.floor((end - t) / period + 1e-9).astype(int), 0, 5)
    amps = 0.2 + 0.05 * k
    phase = 2 * _m.pi * f * (t - end) + 0.9  # the window's ends are not zero crossings
    traj = Trajectory(
        t=t, x=0.2 * t, y=np.zeros_like(t), yaw=0.05 * np.sin(phase), fin_angle=amps * np.sin(phase)
    )
    window = (end - 5 * period, end)
    cycles = phase_cycles(traj, f, window, reference="fin_angle", bins=256)
    assert cycles["cycles"] == 5
    per_cycle = 0.5 * np.ptp(cycles["series"]["fin_angle"]["cycles"], axis=1)
    assert per_cycle == pytest.approx(0.2 + 0.05 * np.arange(5)[::-1], rel=2e-2)
    assert 0.5 * np.ptp(cycles["series"]["fin_angle"]["mean"]) == pytest.approx(0.3, rel=2e-2)
