"""The paper's Figures 7-14 (ucika_ros.analysis.figures)."""

import numpy as np
import pytest

from ucika_ros.analysis.figures import point_f, write_paper_figures

EXPECTED = ["fig07_link_angles.png", "fig08_point_f.png", "fig09_x.png", "fig10_y.png",
            "fig11_speed_x.png", "fig12_speed_y.png", "fig13_swing.png", "fig14_fin.png"]


@pytest.fixture(scope="module")
def short_run():
    from ucika_ros.model import load_parameters, simulate

    return simulate(load_parameters(), duration=6.0, output_rate=50.0)


def test_write_paper_figures_makes_eight_pngs(short_run, tmp_path):
    paths = write_paper_figures(short_run, tmp_path / "figs")
    assert [p.name for p in paths] == EXPECTED
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_a_run_too_short_for_metrics_still_gets_figures(tmp_path):
    from ucika_ros.model import load_parameters, simulate

    res = simulate(load_parameters(), duration=1.0, output_rate=50.0)
    assert len(write_paper_figures(res, tmp_path)) == 8


def test_point_f_at_zero_angles(short_run):
    p = short_run.params
    xf, yf = point_f(short_run)
    assert xf[0] == pytest.approx(p["linkage.mo"] + p["linkage.oc"] + p["linkage.cf"])
    assert yf[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(xf <= xf[0] + 1e-12)
