"""What the report figures draw (compare's and the batch's), asserted on matplotlib's artists:
both windows and both records visible, a padded spectrum on a sensible range, error bars
from the per-period spread, "mean of N periods", path plots on comparable scales."""

import math

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.container import ErrorbarContainer

from ucika_ros.analysis import plotting
from ucika_ros.analysis.compare import compare, write_report
from ucika_ros.analysis.synthetic import clip, synthetic_trajectory

FREQUENCY = 0.8


@pytest.fixture
def drawn(monkeypatch):
    """Every figure a report saves, by file stem."""
    figures = {}
    save = plotting.save_figure

    def keep(fig, path, fmt="png", dpi=150):
        figures[path.stem if hasattr(path, "stem") else str(path)] = fig
        return save(fig, path, fmt, dpi)

    monkeypatch.setattr(plotting, "save_figure", keep)
    return figures


@pytest.fixture(scope="module")
def steady():
    """A 40 s from-rest record against a 7 s clip of it cut mid-swim (5 periods)."""
    full = synthetic_trajectory(duration=40, rate=50, frequency=FREQUENCY, tau=5.0, speed=0.25)
    return full, clip(full, 30.0, 37.0)


def _labelled(artists, text):
    return [a for a in artists if text in str(a.get_label())]


def test_the_speed_figure_shows_both_windows_and_both_records(steady, drawn, tmp_path):
    comp = compare(*steady)
    write_report(comp, tmp_path)
    ax = drawn["speed"].axes[0]
    run_span, tank_span = (_labelled(ax.patches, f"{side} compared window")[0] for side in ("run", "tank"))
    # The run's window filled, the trial's hatched and unfilled: both visible where they overlap.
    assert run_span.get_fill() and run_span.get_facecolor()[3] > 0 and not run_span.get_hatch()
    assert tank_span.get_hatch() == "///" and tank_span.get_facecolor()[3] == 0
    assert run_span.get_edgecolor() != tank_span.get_edgecolor()
    # The mid-swim clip is placed at the run's window: the two windows end together.
    ends = [s.get_x() + s.get_width() for s in (run_span, tank_span)]
    assert ends[0] == pytest.approx(ends[1], abs=0.05)
    run_line = _labelled(ax.lines, "run: one-period average")[0]
    tank_line = _labelled(ax.lines, "tank: one-period average")[0]
    assert run_line.get_linestyle() != tank_line.get_linestyle()
    lo, hi = ax.get_xlim()
    for line in (run_line, tank_line):
        x = np.asarray(line.get_xdata())
        assert x.size > 3 and lo <= x.min() and x.max() <= hi


def test_the_path_figure_draws_both_paths_on_comparable_scales(steady, drawn, tmp_path):
    """Each path over the same length of time: the model's from-rest record and the 7 s clip
    cover the same distance (not a 40 s path beside a 6 s one)."""
    comp = compare(*steady)
    write_report(comp, tmp_path)
    ax = drawn["path"].axes[0]
    run_path, tank_path = (_labelled(ax.lines, side)[0] for side in ("run (", "tank ("))
    extents = [np.ptp(np.asarray(line.get_xdata())) for line in (run_path, tank_path)]
    assert extents[0] == pytest.approx(extents[1], rel=0.05)
    window = comp.tank_metrics["cruise_window_end"] - comp.tank_metrics["cruise_window_start"]
    assert extents[1] == pytest.approx(0.25 * window, rel=0.02)  # U x the compared window
    assert ax.get_aspect() == 1.0


def test_the_spectrum_is_padded_on_a_sensible_range_with_both_lines_visible(steady, drawn, tmp_path):
    comp = compare(*steady)
    write_report(comp, tmp_path)
    ax = drawn["spectrum"].axes[0]
    assert ax.get_yscale() == "log"
    run_line, tank_line = (
        next(line for line in ax.lines if str(line.get_label()).startswith(side))
        for side in ("run ", "tank ")
    )
    window = comp.tank_metrics["cruise_window_end"] - comp.tank_metrics["cruise_window_start"]
    f = np.asarray(tank_line.get_xdata())
    # Zero-padded x8: bins 8 times finer than the window's 1/T (0.14 Hz for 7 s).
    assert np.median(np.diff(f)) == pytest.approx(1.0 / (8 * window), rel=0.02)
    # The peak is at the tail-beat frequency, within one padded bin.
    power = np.asarray(tank_line.get_ydata())
    assert f[np.argmax(power)] == pytest.approx(FREQUENCY, abs=1.0 / (8 * window))
    top = max(power.max(), np.asarray(run_line.get_ydata()).max())
    # x up to 5 tail-beat frequencies, y six decades under the top, not 1e-13 to 1e2.
    assert ax.get_xlim() == pytest.approx(
        (0.0, 5 * max(comp.run_metrics["tail_beat_frequency"], FREQUENCY)), rel=1e-3
    )
    low, high = ax.get_ylim()
    assert high / low == pytest.approx(3e6) and high == pytest.approx(3 * top, rel=1e-6)
    # The run over the trial, in another style, so that neither hides the other.
    assert run_line.get_zorder() > tank_line.get_zorder()
    assert run_line.get_linestyle() != tank_line.get_linestyle()
    assert run_line.get_linewidth() < tank_line.get_linewidth()


@pytest.mark.parametrize("end", [37.0, 32.6])
def test_the_cycles_figure_says_mean_of_n_periods_with_a_spread_band(steady, drawn, tmp_path, end):
    """Every whole period of the compared windows is a cycle (5 of the 7 s clip's window, 2 of
    the 2.6 s clip's): "mean of N periods" and a +-1 s.d. band over them."""
    full, _ = steady
    comp = compare(full, clip(full, 30.0, end))
    write_report(comp, tmp_path)
    n_run, n_tank = (int(comp.cycles[side]["cycles"]) for side in ("run", "tank"))
    assert n_tank == int(comp.tank_metrics["cruise_periods"] + 1e-6) == (5 if end == 37.0 else 2)
    assert n_run == 5
    for ax in drawn["cycles"].axes:
        labels = [str(line.get_label()) for line in ax.lines]
        bands = [str(c.get_label()) for c in ax.collections if isinstance(c, PolyCollection)]
        for side, n in (("run", n_run), ("tank", n_tank)):
            assert f"{side}: mean of {n} periods" in labels
            assert f"{side}: ±1 s.d. over its {n} periods" in bands


def test_batch_plots_have_error_bars_from_the_per_period_spread(drawn, tmp_path):
    from ucika_ros.analysis.batch import BATCH_QUANTITIES, BatchResult, write_batch_report

    keys = [k for k, _ in BATCH_QUANTITIES]
    rows = []
    for i, f in enumerate((0.6, 0.9, 1.2)):
        tank = {k: 0.1 * (i + 1) * (j + 1) for j, k in enumerate(keys)}
        spread = {k: 0.01 * (i + 1) * (j + 1) for j, k in enumerate(keys)}
        rows.append({"file": f"t{i}.csv", "frequency": f, "tank": tank, "model": tank, "tank_spread": spread})
    rows.append({"file": "bad.csv", "error": "unreadable"})
    curve = {"frequency": [0.5, 1.3]} | {k: [0.1, 0.5] for k in keys}
    write_batch_report(BatchResult(model="calibrated", rows=rows, curve=curve), tmp_path)
    for ax, key in zip(drawn["batch"].axes, keys):
        bars = [c for c in ax.containers if isinstance(c, ErrorbarContainer)]
        assert len(bars) == 1 and bars[0].has_yerr, key
        segments = bars[0].lines[2][0].get_segments()
        half = [0.5 * (seg[:, 1].max() - seg[:, 1].min()) for seg in segments]
        assert half == pytest.approx([r["tank_spread"][key] for r in rows[:3]]), key
        assert "s.d. over their periods" in str(bars[0].get_label())


def test_a_batch_trial_measured_by_the_metrics_gets_a_strouhal_error_bar(steady):
    """The spreads of compare's tank metrics (what batch rows carry) include St, BL/s and stride."""
    comp = compare(*steady)
    spread = comp.tank_metrics["spread"]
    for key in ("cruise_speed", "strouhal", "body_lengths_per_second", "stride_length", "tail_amplitude"):
        assert spread[key] is not None and math.isfinite(spread[key]) and spread[key] >= 0, key
