"""Tail linkage, eqs. 2-8: the paper's Figure 7 numbers and the solver's behaviour."""

import math

import numpy as np
import pytest

from ucika_ros.analysis.reproduce import PAPER, linkage_amplitudes
from ucika_ros.model import LinkageError, Parameters, TailLinkage
from ucika_ros.model.polynomial import OddPolynomialLinkage

PARAMS = Parameters.defaults()


@pytest.fixture(scope="module")
def amplitudes():
    return linkage_amplitudes(PARAMS, frequency=1.0)


@pytest.mark.parametrize(
    "name,key",
    [
        ("theta1_amplitude", "theta1"),
        ("theta3_amplitude", "theta3"),
        ("theta1_rate_amplitude", "theta1_rate"),
        ("theta3_rate_amplitude", "theta3_rate"),
        ("theta1_accel_amplitude", "theta1_accel"),
        ("theta3_accel_amplitude", "theta3_accel"),
        ("lambda", "lambda"),
    ],
)
def test_figure7_numbers_within_0_1_percent(amplitudes, name, key):
    paper = PAPER[name][0]
    assert amplitudes[key] == pytest.approx(paper, rel=1e-3)


def test_solution_satisfies_eqs_2_to_5():
    link = TailLinkage.from_parameters(PARAMS)
    ob, oc, de, ec = link.ob, link.oc, link.de, link.ec
    for theta1 in np.linspace(-0.6, 0.6, 25):
        s = link.solve(float(theta1))
        residuals = [
            s.do - s.db * math.cos(s.theta2) + ob * math.cos(theta1),
            s.db * math.sin(s.theta2) - ob * math.sin(theta1),
            ec * math.cos(s.theta3) - s.do + de * math.cos(s.theta2) - oc * math.cos(theta1),
            ec * math.sin(s.theta3) + de * math.sin(s.theta2) - oc * math.sin(theta1),
        ]
        assert max(abs(r) for r in residuals) < 1e-12


def test_rates_and_accelerations_match_finite_differences():
    link = TailLinkage.from_parameters(PARAMS)
    a, w = math.pi / 24, 2 * math.pi
    t = np.linspace(0.0, 1.0, 4001)
    sol = [
        link.solve(a * math.sin(w * ti), a * w * math.cos(w * ti), -a * w * w * math.sin(w * ti)) for ti in t
    ]
    theta3 = np.array([s.theta3 for s in sol])
    rate = np.array([s.theta3_rate for s in sol])
    accel = np.array([s.theta3_accel for s in sol])
    dt = t[1] - t[0]
    assert np.max(np.abs(np.gradient(theta3, dt) - rate)[2:-2]) < 1e-5 * np.max(rate)
    assert np.max(np.abs(np.gradient(rate, dt) - accel)[2:-2]) < 1e-5 * np.max(accel)


def test_exact_is_not_the_linear_law():
    """At 7.5 deg the exact theta3 exceeds lambda * theta1 (16.177 vs 16.09 deg)."""
    link = TailLinkage.from_parameters(PARAMS)
    a = math.pi / 24
    assert math.degrees(link.solve(a).theta3) == pytest.approx(16.177, rel=1e-4)
    assert math.degrees(link.lam * a) == pytest.approx(16.093, rel=1e-3)
    linear = TailLinkage.from_parameters(PARAMS.replace({"linkage.solution": "linear"}))
    assert linear.solve(a).theta3 == pytest.approx(link.lam * a, rel=1e-15)


@pytest.mark.parametrize("theta1", [0.8, -0.8, 1.5, float("nan"), float("inf")])
def test_outside_the_closing_range_is_an_error_not_nan(theta1):
    link = TailLinkage.from_parameters(PARAMS)
    with pytest.raises(LinkageError, match="theta1"):
        link.solve(theta1)


def test_closing_limit_is_where_the_solution_stops():
    link = TailLinkage.from_parameters(PARAMS)
    limit = link.max_theta1
    assert 0.5 < limit < 0.8
    assert math.isfinite(link.solve(limit * 0.999).theta3)
    with pytest.raises(LinkageError):
        link.solve(limit * 1.01)


def test_polynomial_representation_matches_exact_solution():
    link = TailLinkage.from_parameters(PARAMS)
    poly = OddPolynomialLinkage.fit(link, PARAMS["motor.amplitude"])
    for theta1 in np.linspace(-poly.limit, poly.limit, 101):
        exact = link.solve(float(theta1), 0.7, -3.0)
        p = poly.evaluate(float(theta1), 0.7, -3.0)
        assert p[0] == pytest.approx(exact.theta3, abs=1e-12)
        assert p[1] == pytest.approx(exact.theta3_rate, rel=1e-9, abs=1e-12)
        assert p[2] == pytest.approx(exact.theta3_accel, rel=1e-8, abs=1e-10)
    # Beyond the fitted range it falls back to the exact solution.
    beyond = poly.limit * 1.5
    assert poly.evaluate(beyond, 0.0, 0.0)[0] == link.solve(beyond).theta3


def test_linkage_amplitudes_kept_on_disk_are_the_computed_ones(tmp_path, monkeypatch):
    # reproduce keeps the 4000 solutions' maxima next to the compiled model: read back, every
    # bit is the computation's; a damaged file is computed again; another geometry is its own.
    from ucika_ros.analysis import reproduce
    from ucika_ros.model import jit

    monkeypatch.setattr(jit, "cache_dir", lambda: tmp_path)
    reproduce._stored_amplitudes.cache_clear()
    link = TailLinkage.from_parameters(PARAMS)
    key = (link.ob, link.oc, link.de, link.ec, link.cf, link.mo, link.solution)
    computed = dict(reproduce._linkage_amplitudes(key, float(PARAMS["motor.amplitude"]), 1.0, 4000))
    try:
        assert linkage_amplitudes(PARAMS, frequency=1.0) == computed
        (stored,) = (tmp_path / "linkage_amplitudes").glob("*.json")
        reproduce._stored_amplitudes.cache_clear()
        monkeypatch.setattr(reproduce, "_linkage_amplitudes", lambda *a: pytest.fail("computed again"))
        read = linkage_amplitudes(PARAMS, frequency=1.0)
        assert read == computed and all(type(v) is float for v in read.values())
        monkeypatch.undo()
        monkeypatch.setattr(jit, "cache_dir", lambda: tmp_path)
        stored.write_text('[["theta1", ')
        reproduce._stored_amplitudes.cache_clear()
        assert linkage_amplitudes(PARAMS, frequency=1.0) == computed
        other = linkage_amplitudes(PARAMS.replace({"linkage.oc": PARAMS["linkage.oc"] * 1.01}), frequency=1.0)
        assert other["theta3"] != computed["theta3"]
        assert len(list((tmp_path / "linkage_amplitudes").glob("*.json"))) == 2
    finally:
        reproduce._stored_amplitudes.cache_clear()
