"""The settling rule (analysis.steady): every model run compared with or fitted to steady
data is on its limit cycle, or refused with a message naming --duration."""

import math

import pytest

from ucika_ros.analysis.compare import compare
from ucika_ros.analysis.fit import fit_parameters, write_fit_outputs
from ucika_ros.analysis.metrics import compute_metrics
from ucika_ros.analysis.steady import STEADY_DRIFT, NotSettledError, settled_run
from ucika_ros.analysis.trajectory import from_sim_result
from ucika_ros.model import MotorCurve, load_parameters, simulate

CALIBRATED = load_parameters(profile="calibrated")


def _summary(tmp_path, speed, frequency):
    path = tmp_path / "trial.yaml"
    path.write_text(
        "source: synthetic\nquantities:\n"
        f"  cruise_speed: {{value: {speed}, unit: m/s}}\n"
        f"  tail_beat_frequency: {{value: {frequency}, unit: Hz}}\n"
    )
    return path


def _speed_at(params, frequency, duration):
    torque = MotorCurve.from_parameters(params).torque_for_frequency(frequency)
    result = simulate(params, duration=duration, torque=torque, output_rate=50.0)
    return compute_metrics(
        from_sim_result(result, with_tail=False), periods=5, frequency=frequency
    ).cruise_speed


def test_settled_run_reaches_the_limit_cycle_and_a_short_given_run_is_refused():
    result, duration, drift = settled_run(CALIBRATED, 0.5, 5)
    assert abs(drift) <= STEADY_DRIFT and duration > 40.0
    with pytest.raises(NotSettledError, match="--duration"):
        settled_run(CALIBRATED, 0.5, 5, duration=40.0)


def test_compare_refuses_an_unsettled_model_run(tmp_path):
    trial = _summary(tmp_path, 0.15, 0.5)
    with pytest.raises(NotSettledError, match="--duration"):
        compare(None, trial, model="calibrated", model_duration=40.0)
    comp = compare(None, trial, model="calibrated")
    assert comp.settings["model"]["duration"] > 40.0


def test_a_fit_to_cruising_figures_is_fitted_at_the_limit_cycle(tmp_path):
    """The issue's case: a target faster than the model's start. A 40 s fit matched the end of
    the transient; the settled fit's model, run twice as long, still swims at the target's speed."""
    target = 0.243
    trial = _summary(tmp_path, target, 0.75)
    fit = fit_parameters(trial, ["drag.cx"], base_params=CALIBRATED, max_nfev=20, bounds="drag.cx=0.02:1")
    assert fit.settled and abs(fit.drift_after) <= STEADY_DRIFT
    assert fit.metrics_after["cruise_speed"] == pytest.approx(target, rel=2e-3)
    # The before column is on the limit cycle too (calibrated at 0.75 Hz: about 0.216 m/s).
    assert fit.metrics_before["cruise_speed"] == pytest.approx(
        _speed_at(CALIBRATED, 0.75, 2 * fit.duration), rel=3e-3
    )
    longer = _speed_at(fit.params, 0.75, 2 * fit.duration)
    assert longer == pytest.approx(target, rel=5e-3), (longer, fit.duration)
    text = write_fit_outputs(fit, tmp_path / "fitted.yaml")[0].read_text()
    assert "fitted at the limit cycle" in text and f"{fit.duration:g} s run" in text


def test_a_fit_with_a_duration_short_of_the_limit_cycle_is_refused(tmp_path):
    trial = _summary(tmp_path, 0.243, 0.75)
    with pytest.raises(NotSettledError, match="--duration"):
        fit_parameters(trial, ["drag.cx"], base_params=CALIBRATED, duration=40.0, max_nfev=5)


def test_a_parameter_at_its_bound_has_no_interval(tmp_path):
    trial = _summary(tmp_path, 0.243, 0.75)
    # The speed wants drag.cx of about 0.10 (docs/analysis.md): held at 0.15 or above, it stops at 0.15.
    fit = fit_parameters(trial, ["drag.cx"], base_params=CALIBRATED, max_nfev=10, bounds="drag.cx=0.15:1")
    assert fit.at_bound == {"drag.cx": "lower"}
    assert fit.stderr == [None] and fit.values[0] == pytest.approx(0.15)
    assert any("lower bound" in n for n in fit.notes)
    text = write_fit_outputs(fit, tmp_path / "fitted.yaml")[0].read_text()
    assert "at its lower bound: no interval" in text and "+-" not in text.split("cost")[0]
    assert "at lower bound" in fit.table()
    assert not math.isnan(fit.values[0])


def test_a_sweep_settles_each_run_or_says_which_are_not():
    from ucika_ros.analysis.sweep import sweep

    settled = sweep(["frequency=0.5:0.5:1"], base_params=CALIBRATED, workers=1, progress=False)
    row = settled.rows[0]
    assert row["error"] is None and row["run_duration"] > 40.0 and abs(row["cruise_drift"]) <= STEADY_DRIFT
    assert settled.duration is None
    short = sweep(["frequency=0.5:0.5:1"], base_params=CALIBRATED, duration=40.0, workers=1, progress=False)
    assert abs(short.rows[0]["cruise_drift"]) > STEADY_DRIFT
    assert any("--duration" in n and "limit cycle" in n for n in short.notes)
    # The 40 s run is the transient: 35 % slow at 0.5 Hz.
    assert short.rows[0]["cruise_speed"] < 0.8 * row["cruise_speed"]


class _FakeProblem:
    """The attributes of a fit problem that the settling rule reads and sets."""

    def __init__(self, duration, fixed=None):
        from ucika_ros.analysis.fit import SearchRuns

        self.duration = duration
        self.fixed_duration = fixed
        self.settle_frequency = 1.0
        self.settle_periods = 5
        self.search = SearchRuns()
        self.cache = {"stale": 1}


def test_every_run_of_a_fit_search_is_lengthened_to_its_limit_cycle(monkeypatch):
    """A run of the search that drifts makes every later run longer (and is itself rerun) until
    it settles; a given --duration is refused instead; past 480 s the run is counted."""
    from ucika_ros.analysis import steady
    from ucika_ros.analysis.fit import _settled_evaluation

    # A transient that decays as 0.3 exp(-t / 40 s): settled (0.2 %) after 200 s.
    monkeypatch.setattr(steady, "run_drift", lambda result, f, n: 0.3 * math.exp(-result / 40.0))
    problem = _FakeProblem(45.0)
    result, drift = _settled_evaluation(problem, lambda: problem.duration)
    assert result == 360.0 == problem.duration and abs(drift) <= STEADY_DRIFT
    assert (problem.search.runs, problem.search.lengthened, problem.search.unsettled) == (1, 3, [])
    assert problem.cache == {}
    # The next run starts at the longer length and needs nothing more.
    _settled_evaluation(problem, lambda: problem.duration)
    assert (problem.search.runs, problem.search.lengthened) == (2, 3)
    assert "2 model runs, their length doubled 3 times" in problem.search.summary()
    fixed = _FakeProblem(45.0, fixed=45.0)
    with pytest.raises(NotSettledError, match=r"after 45 s.*--duration 90"):
        _settled_evaluation(fixed, lambda: fixed.duration)
    # A transient slower than 480 s: the run is kept, counted and said.
    monkeypatch.setattr(steady, "run_drift", lambda result, f, n: 0.3 * math.exp(-result / 400.0))
    slow = _FakeProblem(45.0)
    result, drift = _settled_evaluation(slow, lambda: slow.duration)
    assert result == 480.0 and slow.search.unsettled == [(480.0, drift)]
    assert "1 still not settled at 480 s" in slow.search.summary()


def test_a_fit_to_cruising_figures_settles_every_run_of_its_search(tmp_path):
    """Started at a drag the model settles fast with, the search reaches one that settles later:
    the runs are lengthened as it goes, and the fitted yaml says so."""
    trial = _summary(tmp_path, 0.243, 0.75)
    fit = fit_parameters(
        trial, ["drag.cx"], base_params=CALIBRATED, x0={"drag.cx": 1.0}, max_nfev=20, bounds="drag.cx=0.02:2"
    )
    assert fit.search["runs"] >= fit.nfev and fit.search["unsettled"] == []
    assert fit.search["lengthened"] >= 1 and abs(fit.drift_after) <= STEADY_DRIFT
    assert fit.metrics_after["cruise_speed"] == pytest.approx(0.243, rel=2e-3)
    text = write_fit_outputs(fit, tmp_path / "fitted.yaml")[0].read_text()
    assert (
        f"search: {fit.search['runs']} model runs, their length doubled {fit.search['lengthened']} times"
        in text
    )


def test_an_optimizer_evaluation_off_its_limit_cycle_is_refused_naming_max_duration():
    """`ucika optimize` follows the same rule: its own efficiency check loosened, a 32 s run of
    the default design (13 % speed drift across its window) is still refused."""
    from ucika_ros.analysis.optimize import EvalSettings, evaluate_design

    base = load_parameters().to_flat()
    short = evaluate_design({}, base, EvalSettings(duration=16.0, max_duration=32.0, drift_tolerance=10.0))
    assert short["margin_model"] < 0 and abs(short["cruise_drift"]) > STEADY_DRIFT
    assert "not on its limit cycle after 32 s" in short["error"] and "--max-duration 64" in short["error"]
    row = evaluate_design({}, base, EvalSettings(drift_tolerance=10.0, output_rate=50.0))
    assert row["margin_model"] > 0 and abs(row["cruise_drift"]) <= STEADY_DRIFT and row["duration"] > 32.0


def test_cli_sweep_refuses_runs_short_of_their_limit_cycle(tmp_path, capsys):
    from ucika_ros.cli.main import main

    out = tmp_path / "sw"
    args = ["sweep", "--param", "frequency=1:1.5:2", "--duration", "8", "--workers", "1", "--no-progress"]
    assert main(args + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "2 of 2 runs are not on their limit cycle after 8 s" in err and "--duration 16" in err
    assert len(err.strip().splitlines()) == 1 and not (out / "sweep.csv").exists()
    # --transient tabulates them, and the figures say what they are.
    assert main(args + ["--out", str(out), "--transient"]) == 0
    assert (out / "sweep.csv").is_file()
    assert main(["sweep", "--param", "frequency=1:1.5:2", "--transient", "--out", str(out)]) == 2
    assert "--transient needs --duration" in capsys.readouterr().err


def test_a_fit_to_one_cruise_speed_claims_no_interval(tmp_path):
    """The runs beat at the summary's frequency by construction: its frequency is no residual,
    so one cruise speed fitting one parameter leaves no degrees of freedom (no error bar), not
    an error of 1e-7 from a residual that is zero whatever the parameters."""
    trial = _summary(tmp_path, 0.243, 0.75)
    fit = fit_parameters(trial, ["drag.cx"], base_params=CALIBRATED, max_nfev=20, bounds="drag.cx=0.02:1")
    assert fit.n_residuals == 1 and fit.stderr == [None]
    assert any("tail_beat_frequency is not a residual" in n for n in fit.notes)
    assert any("no degrees of freedom" in n for n in fit.notes)
