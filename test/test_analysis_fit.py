"""Least-squares identification (ucika_ros.analysis.fit, `ucika fit`)."""

from pathlib import Path

import numpy as np
import pytest

from ucika_ros.analysis.errors import AnalysisError
from ucika_ros.analysis.fit import default_bounds, fit_parameters, parse_bounds, write_fit_outputs
from ucika_ros.analysis.tank import write_tank_csv
from ucika_ros.analysis.trajectory import Trajectory, from_sim_result
from ucika_ros.cli.main import main
from ucika_ros.model import load_parameters, simulate

TRUE = {"drag.cx": 0.55, "fin.spring_stiffness": 7.0}
# The fits below are tests of the method, pinned to one profile (the printed reading, whose
# 6 s trials determine both parameters well), not to whichever profile is the default.
PAPER = load_parameters(profile="paper")


@pytest.fixture(scope="module")
def noisy_trial():
    """A synthetic tank trial: the model with perturbed parameters, plus tracking noise."""
    params = PAPER.replace(TRUE)
    tr = from_sim_result(simulate(params, duration=6.0, output_rate=50.0), with_tail=False)
    rng = np.random.default_rng(0)
    n = len(tr)
    return Trajectory(t=tr.t, x=tr.x + rng.normal(0, 0.002, n), y=tr.y + rng.normal(0, 0.002, n),
                      yaw=tr.yaw + rng.normal(0, 0.01, n), fin_angle=tr.fin_angle + rng.normal(0, 0.01, n),
                      source="synthetic tank trial")


def test_fit_recovers_known_parameters_from_a_noisy_trial(noisy_trial, tmp_path):
    fit = fit_parameters(noisy_trial, list(TRUE), use=("series",), base_params=PAPER)
    assert fit.success and fit.names == ["drag.cx", "fin.spring_stiffness", "time_offset"]
    for name, value, err in zip(fit.names, fit.values, fit.stderr):
        truth = TRUE.get(name, 0.0)
        assert err is not None and err > 0
        assert abs(value - truth) < max(4 * err, 0.02 * abs(truth)), (name, value, err)
    assert fit.cost_after < fit.cost_before
    assert fit.rmse_after["x"] < 0.5 * fit.rmse_before["x"]
    paths = write_fit_outputs(fit, tmp_path / "fitted.yaml", source="synthetic")
    # The written file loads as it is and holds the fitted values.
    loaded = load_parameters(paths[0])
    assert loaded["drag.cx"] == pytest.approx(fit.values[0])
    assert loaded["fin.spring_stiffness"] == pytest.approx(fit.values[1])
    assert "+-" in paths[0].read_text().splitlines()[2]
    assert paths[1].name == "fitted.fit.json" and paths[2].name == "fitted.fit.md"


def test_fit_to_a_summary_metric(tmp_path):
    summary = tmp_path / "s.yaml"
    summary.write_text("source: test\nquantities:\n  cruise_speed: {value: 0.2, unit: m/s}\n")
    fit = fit_parameters(summary, ["drag.cx"], duration=12.0, periods=3, base_params=PAPER)
    assert fit.names == ["drag.cx"] and fit.stderr == [None]
    assert fit.metrics_after["cruise_speed"] == pytest.approx(0.2, rel=2e-3)
    assert fit.values[0] > 0.4          # slower than the default run: more drag
    assert any("no degrees of freedom" in n for n in fit.notes)


def test_bounds_parsing_and_defaults():
    params = load_parameters()
    assert parse_bounds("drag.cx=0.1:2, fin.spring_stiffness=1:50") == {"drag.cx": (0.1, 2.0),
                                                                        "fin.spring_stiffness": (1.0, 50.0)}
    cx = params["drag.cx"]
    assert default_bounds(params, "drag.cx") == pytest.approx((cx / 10, cx * 10))
    with pytest.raises(AnalysisError, match="LO"):
        parse_bounds("drag.cx=2:1")
    with pytest.raises(AnalysisError, match="NAME=LO:HI"):
        parse_bounds("drag.cx=2")
    with pytest.raises(AnalysisError, match="unknown parameter"):
        default_bounds(params, "drag.nope")
    with pytest.raises(AnalysisError, match="not a number"):
        default_bounds(params, "integrator.method")


def test_fit_rejects_too_little_data(tmp_path):
    summary = tmp_path / "s.yaml"
    summary.write_text("source: test\nquantities:\n  cruise_speed: {value: 0.2, unit: m/s}\n")
    with pytest.raises(AnalysisError, match="cannot determine 2 parameters"):
        fit_parameters(summary, ["drag.cx", "drag.cy"], duration=8.0, periods=3)


def test_cli_fit(noisy_trial, tmp_path, capsys):
    csv = write_tank_csv(noisy_trial, tmp_path / "trial.csv")
    out = tmp_path / "fit" / "params.yaml"
    code = main(["fit", str(csv), "--params", "drag.cx,fin.spring_stiffness", "--bounds", "drag.cx=0.1:2",
                 "--use", "series", "--out", str(out), "--report", str(tmp_path / "rep"),
                 "--profile", "paper"])
    assert code == 0
    text = capsys.readouterr().out
    assert "drag.cx" in text and "time_offset" in text
    assert load_parameters(out)["drag.cx"] == pytest.approx(0.55, rel=0.03)
    import json

    before = json.loads((tmp_path / "rep" / "before" / "metrics.json").read_text())
    after = json.loads((tmp_path / "rep" / "after" / "metrics.json").read_text())
    assert after["rmse"]["position"] < 0.5 * before["rmse"]["position"]
    assert main(["fit", str(csv), "--params", "drag.cx", "--use", "both", "--out", str(out)]) == 2


def test_a_trial_of_the_model_itself_is_fitted_exactly():
    """Series and metric residuals vanish at the true values (same spans, same estimates)."""
    # the paper profile (12.8 s transient): the calibrated one still accelerates at 6 s, where the
    # cruise-speed estimate depends on the sampling (0.5 % between 50 Hz and the fit's rate)
    params = load_parameters(profile="paper")
    tr = from_sim_result(simulate(params, duration=6.0, output_rate=50.0))
    fit = fit_parameters(tr, ["drag.cx"], base_params=params, x0={"drag.cx": 0.5})
    assert fit.values[0] == pytest.approx(params["drag.cx"], rel=1e-4)
    assert abs(fit.values[1]) < 1e-4                        # time_offset
    for key in ("cruise_speed", "yaw_amplitude", "lateral_amplitude", "strouhal"):
        assert fit.metrics_after[key] == pytest.approx(fit.metrics_target[key], rel=1e-3), key
