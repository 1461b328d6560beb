"""The fin model's validity bound watched live (engine.fin_validity), without ROS: the monitor
on synthetic ticks, and a SimEngine driven at 1 Hz on `calibrated` (k ~ 0.6 > 0.2) against the
offline figure of model.simulate.fin_reduced_frequency."""

from __future__ import annotations

import math

import pytest

from ucika_ros.engine import NS_PER_S, SimEngine
from ucika_ros.engine.fin_validity import ReducedFrequencyMonitor
from ucika_ros.model.dynamics import FishModel
from ucika_ros.model.motor import PhaseActuation
from ucika_ros.model.parameters import load_profile

pytestmark = pytest.mark.without_ros

CHORD = 0.056  # m
TICK = 0.02  # s: fish_sim's publish period at 50 Hz


def feed(monitor, duration, frequency, position, t0=0.0, rate=None):
    """Ticks of a tail beating at ``frequency`` [Hz] while M is at ``position(t)`` (x [m]):
    the changes of ``exceeded`` as (t, exceeded)."""
    changes = []
    n = round(duration / TICK)
    for i in range(n + 1):
        t = t0 + i * TICK
        r = math.cos(2.0 * math.pi * frequency * t) if rate is None else rate(t)
        if monitor.add(t, r, position(t), 0.0):
            changes.append((t, monitor.exceeded))
    return changes


def test_cruise_past_the_bound_gives_k_and_warns_naming_the_parameter():
    f, u = 1.0, 0.25
    monitor = ReducedFrequencyMonitor(CHORD, 0.2)
    changes = feed(monitor, 10.0, f, lambda t: u * t)
    k = math.pi * f * CHORD / u  # 0.70
    assert monitor.frequency == pytest.approx(f, rel=1e-6)
    assert monitor.mean_speed == pytest.approx(u, rel=1e-6)
    assert monitor.reduced_frequency == pytest.approx(k, rel=1e-6)
    assert monitor.exceeded and monitor.settled
    # one change only: the warning starts once, at the end of the third full beat
    assert len(changes) == 1 and changes[0][1] is True
    assert 3.0 < changes[0][0] < 3.3
    text = monitor.message()
    assert "fin.max_reduced_frequency = 0.2" in text and f"{k:.3g}" in text
    values = monitor.values()
    assert values["fin_reduced_frequency"] == pytest.approx(k, rel=1e-6)
    assert values["fin_max_reduced_frequency"] == 0.2


def test_cruise_within_the_bound_stays_quiet():
    monitor = ReducedFrequencyMonitor(CHORD, 1.0)
    assert feed(monitor, 10.0, 1.0, lambda t: 0.25 * t) == []
    assert monitor.reduced_frequency == pytest.approx(math.pi * CHORD / 0.25, rel=1e-6)
    assert not monitor.exceeded and monitor.message() is None


def test_a_fish_at_rest_or_starting_gives_no_k_and_no_nan():
    monitor = ReducedFrequencyMonitor(CHORD, 0.2)
    assert feed(monitor, 10.0, 1.0, lambda t: 0.0) == []  # beating in place: U = 0
    assert monitor.frequency == pytest.approx(1.0, rel=1e-6)
    assert monitor.mean_speed == 0.0
    assert monitor.reduced_frequency is None and not monitor.exceeded
    assert monitor.values()["fin_reduced_frequency"] == "n/a"
    # accelerating from rest (time constant 5 s to 0.25 m/s): no warning while the per-beat
    # speeds still differ by more than 2 %, then one once they agree (k is then ~0.7)
    tau, u = 5.0, 0.25
    monitor = ReducedFrequencyMonitor(CHORD, 0.2)
    changes = feed(monitor, 40.0, 1.0, lambda t: u * (t - tau * (1.0 - math.exp(-t / tau))))
    assert [on for _, on in changes] == [True]
    t_warn = changes[0][0]
    # per-beat speed u (1 - e^{-t/tau}) rises by about u e^{-t/tau} / tau per beat: the two
    # beats apart agree to 2 % of u once 2 e^{-t/tau} / tau < 0.02 (t > 5 ln 20 = 15 s)
    assert 12.0 < t_warn < 20.0


def test_a_tail_that_stops_beating_clears_the_warning():
    monitor = ReducedFrequencyMonitor(CHORD, 0.2)
    feed(monitor, 10.24, 1.0, lambda t: 0.25 * t)
    assert monitor.exceeded
    # the tail stops at its maximum (10.25 s): 2 periods later it counts as not beating
    changes = feed(monitor, 5.0, 1.0, lambda t: 0.25 * t, t0=10.26, rate=lambda t: 0.0)
    assert [on for _, on in changes] == [False]
    assert 12.25 < changes[0][0] < 12.25 + 3 * TICK
    assert monitor.frequency is None and monitor.message() is None


def test_the_warning_holds_through_a_speed_spread_and_ends_within_the_bound():
    monitor = ReducedFrequencyMonitor(CHORD, 0.5)
    feed(monitor, 10.0, 1.0, lambda t: 0.25 * t)  # k = 0.70: past 0.5
    assert monitor.exceeded
    # speeding up (k falls, the per-beat speeds differ): still past until k < 0.5 ...
    x0 = 0.25 * 10.0
    changes = feed(monitor, 20.0, 1.0, lambda t: x0 + 0.25 * (t - 10.0) + 0.01 * (t - 10.0) ** 2, t0=10.0)
    assert [on for _, on in changes] == [False]
    # ... which is when the mean speed of the last 3 beats passes pi c / 0.5 = 0.352 m/s
    t_end = changes[0][0]
    assert 0.25 + 0.02 * (t_end - 10.0 - 1.5) == pytest.approx(math.pi * CHORD / 0.5, abs=0.02)


def test_memory_is_bounded_and_bad_samples_are_ignored():
    monitor = ReducedFrequencyMonitor(CHORD, 0.2)
    feed(monitor, 200.0, 2.0, lambda t: 0.3 * t)
    assert len(monitor._beats) == ReducedFrequencyMonitor.BEATS
    k = monitor.reduced_frequency
    assert monitor.add(math.nan, 1.0, 0.0, 0.0) is False
    assert monitor.add(300.0, math.inf, 0.0, 0.0) is False
    assert monitor.add(100.0, -1.0, 0.0, 0.0) is False  # time going back
    assert monitor.reduced_frequency == k
    assert monitor.clear() is True and monitor.reduced_frequency is None
    with pytest.raises(ValueError, match="beats"):
        ReducedFrequencyMonitor(CHORD, 0.2, beats=1)


# --------------------------------------------------------------------- the engine


def run_engine(params, frequency: float, duration: float):
    """A SimEngine as fast as possible on a 1-Hz stroke of motor.amplitude (the driver's
    soft start), fed one second of points at a time; returns (engine, fin-validity events,
    status levels seen)."""
    model = FishModel(params)
    phase = PhaseActuation(params["motor.amplitude"], ramp=params["scenario.ramp_time"])
    phase.start(0.0, 2.0 * math.pi * frequency)
    events, levels = [], []
    ref = []
    engine = SimEngine(
        model,
        round(params["integrator.fixed_step"] * NS_PER_S),
        20_000_000,
        real_time_factor=0.0,
        wait_for_actuation=True,
        clock=lambda: 0.0,
        on_fin_validity=events.append,
        on_status=lambda: levels.append(ref[0].status()),
    )
    ref.append(engine)
    grid = 10_000_000
    sent = 0
    while engine.t_ns < duration * NS_PER_S:
        if not engine.can_step():
            times = range(sent, sent + NS_PER_S + 1, grid)
            points = [((s[0],), (s[1],), (s[2],), t - sent) for t in times for s in [phase.sample(t * 1e-9)]]
            engine.add_actuation(sent, points)
            sent += NS_PER_S
        engine.advance(max_steps=10_000, until_ns=round(duration * NS_PER_S))
    assert not engine.waiting
    return engine, events, levels


#: The 1-Hz run of `calibrated` settles slowly: its per-beat speeds agree to 2 % after about
#: 47 s (0.27 m/s, k = 0.65), 0.285 m/s and k = 0.62 at 60 s.
DURATION = 60.0


@pytest.mark.parametrize("bound", [0.2, 1.0])
def test_engine_at_1_hz_on_calibrated_warns_past_the_bound_only(bound):
    from ucika_ros.model.simulate import fin_reduced_frequency, simulate

    params = load_profile("calibrated").replace({"fin.max_reduced_frequency": bound})
    engine, events, levels = run_engine(params, 1.0, DURATION)
    k = engine.fin_validity.reduced_frequency
    # offline, over the same 3 beats (theta1's maxima, at 0.25 s of each period past the
    # soft start's first 1 s)
    offline = simulate(params, duration=DURATION, torque=_torque_for(params, 1.0), output_rate=50.0)
    k_offline, k_max = fin_reduced_frequency(offline, (DURATION - 3.75, DURATION - 0.75))
    assert k_max == bound
    assert k == pytest.approx(k_offline, rel=0.01)
    level, text = engine.status()
    values = engine.status_values()
    assert values["fin_reduced_frequency"] == k
    if k > bound:
        assert level == "WARN" and "fin.max_reduced_frequency" in text
        assert len(events) == 1 and "fin.max_reduced_frequency" in events[0]  # said once
        assert [lv for lv, _ in levels].count("WARN") == 1
        # the bound raised at run time (a model parameter: a new model): OK at once, said
        engine.set_model(FishModel(params.replace({"fin.max_reduced_frequency": 1.0})), engine.dt_ns)
        assert engine.status()[0] == "OK" and events[-1] is None and levels[-1][0] == "OK"
        assert engine.status_values()["fin_max_reduced_frequency"] == 1.0
        engine.set_model(FishModel(params), engine.dt_ns)  # back to 0.2: past it again
        assert engine.status()[0] == "WARN" and len(events) == 3
        engine.reset()  # at rest: nothing measured
        assert engine.status()[0] == "OK" and events[-1] is None
        assert engine.status_values()["fin_reduced_frequency"] == "n/a"
    else:
        assert level == "OK" and events == [] and all(lv == "OK" for lv, _ in levels)


def _torque_for(params, frequency: float) -> float:
    """The torque eq. 22 turns into ``frequency`` [Hz]."""
    return (frequency - params["motor.curve_intercept"]) / params["motor.curve_slope"]


def test_an_offline_bag_carries_the_fin_monitor_as_fish_sim_does_live(tmp_path):
    """`ucika simulate` bags' /diagnostics lacked the live fin monitor's keys. They carry
    them now, fed every tick as fish_sim's engine feeds them: `calibrated` at 1 Hz with the
    bound forced to 0.2 is OK while it speeds up (k unsettled), then WARN naming the
    parameter with k 0.6-0.7 (live: WARN from 47 s, k 0.655); within the bound it stays OK."""
    from ucika_ros.bag import open_bag
    from ucika_ros.bag.offline import write_sim_result
    from ucika_ros.model.simulate import simulate

    ONE_HZ = 4.554644808743169  # N m, eq. 22's torque for 1 Hz on calibrated's motor curve
    for bound in (0.2, 1.0):
        params = load_profile("calibrated").replace({"fin.max_reduced_frequency": bound})
        result = simulate(params, duration=56.0, torque=ONE_HZ, output_rate=50.0)
        bag = tmp_path / f"b{bound}"
        write_sim_result(result, bag)
        statuses = []
        for _, msg in open_bag(bag).decoded("/diagnostics"):
            (status,) = msg.status
            statuses.append((status.level, status.message, {kv.key: kv.value for kv in status.values}))
        assert len(statuses) == 57
        keys = {
            "fin_reduced_frequency",
            "fin_max_reduced_frequency",
            "tail_beat_frequency",
            "beat_mean_speed",
        }
        assert all(keys <= set(values) for _, _, values in statuses)
        level, message, values = statuses[-1]
        assert 0.6 < float(values["fin_reduced_frequency"]) < 0.7
        assert float(values["tail_beat_frequency"]) == pytest.approx(1.0, rel=1e-3)
        assert float(values["commanded_tail_beat_frequency"]) == pytest.approx(1.0, rel=1e-9)
        warned = [t for t, (lvl, text, _) in enumerate(statuses) if lvl == 1]
        if bound == 0.2:
            assert warned and 30 <= warned[0] <= 52 and warned == list(range(warned[0], 57))
            assert "fin.max_reduced_frequency = 0.2" in message
            assert (
                statuses[5][2]["fin_reduced_frequency"] == "n/a"
                or float(statuses[5][2]["fin_reduced_frequency"]) > 0.7
            )
        else:
            assert warned == [] and "fin.max_reduced_frequency" not in message
