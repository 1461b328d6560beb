"""Parameter sweeps (ucika_ros.analysis.sweep, `ucika sweep`)."""

import csv
import importlib.util

import numpy as np
import pytest

from ucika_ros.analysis.errors import AnalysisError
from ucika_ros.analysis.metrics import compute_metrics
from ucika_ros.analysis.sweep import (
    RESULT_COLUMNS,
    grid_points,
    parse_axis,
    run_point,
    sweep,
    write_sweep_csv,
    write_sweep_plots,
)
from ucika_ros.analysis.trajectory import from_sim_result
from ucika_ros.cli.main import main
from ucika_ros.model import load_parameters, simulate
from ucika_ros.model.parameters import ParameterError

DURATION = 8.0
AXES = ["drag.cx=0.3:0.5:2", "frequency=1:1.5:2"]
COMPARED = (
    "cruise_speed",
    "strouhal",
    "froude_efficiency",
    "cost_of_transport",
    "mechanical_power",
    "tail_amplitude",
    "yaw_amplitude",
    "transient_time",
    "torque",
)


def _same(a, b):
    for key in COMPARED:
        assert a[key] == b[key], key


def test_axis_parsing():
    axis = parse_axis("drag.cx=0.2:0.8:4")
    assert axis.name == "drag.cx" and np.allclose(axis.values, [0.2, 0.4, 0.6, 0.8])
    assert parse_axis("frequency=1:1:1").values == (1.0,)
    with pytest.raises(AnalysisError, match="unknown parameter"):
        parse_axis("drag.nope=0:1:2")
    with pytest.raises(AnalysisError, match="START:STOP:N"):
        parse_axis("drag.cx=0:1")
    with pytest.raises(AnalysisError, match="not a numeric"):
        parse_axis("integrator.method=0:1:2")
    with pytest.raises(ParameterError, match="drag.cx"):
        parse_axis("drag.cx=-1:1:3")
    pts = grid_points([parse_axis(a) for a in AXES])
    assert pts == [
        {"drag.cx": 0.3, "frequency": 1.0},
        {"drag.cx": 0.3, "frequency": 1.5},
        {"drag.cx": 0.5, "frequency": 1.0},
        {"drag.cx": 0.5, "frequency": 1.5},
    ]


def test_a_point_matches_a_direct_run():
    base = load_parameters()
    row = run_point({"drag.cx": 0.5}, base.to_flat(), duration=DURATION)
    assert row["error"] is None
    res = simulate(base.replace({"drag.cx": 0.5}), duration=DURATION, output_rate=50.0)
    m = compute_metrics(from_sim_result(res), frequency=1.0)
    assert row["cruise_speed"] == m.cruise_speed and row["strouhal"] == m.strouhal
    assert row["torque"] == pytest.approx(base["scenario.torque"])
    power = res.power_summary((m.cruise_window_start, m.cruise_window_end))
    for key in (
        "froude_efficiency",
        "cost_of_transport",
        "mechanical_power",
        "wake_power",
        "drag_power",
        "energy_residual",
    ):
        assert row[key] == getattr(power, key), key
    assert row["mean_thrust"] == power.thrust
    assert row["froude_efficiency"] == pytest.approx(power.thrust * power.mean_speed / power.mechanical_power)
    assert row["cost_of_transport"] == pytest.approx(
        power.mechanical_power / (base["body.mass"] * 9.80665 * power.mean_speed)
    )
    assert 0 < row["froude_efficiency"] < 1 and row["mechanical_power"] > 0
    assert row["electrical_power_estimate"] is None  # no motor efficiency given
    assert "fin_power" not in row and "motor_power" not in row
    eff = run_point({"motor.efficiency": 0.5}, base.to_flat(), duration=DURATION)
    assert eff["electrical_power_estimate"] >= 2 * eff["mechanical_power"] > 0


def test_a_sweep_equals_the_same_runs_one_by_one(tmp_path):
    base = load_parameters()
    pooled = sweep(AXES, duration=DURATION, workers=2, progress=False)
    assert pooled.backend.startswith("process pool")
    serial = sweep(AXES, duration=DURATION, workers=1, progress=False)
    assert serial.backend == "serial"
    points = grid_points([parse_axis(a) for a in AXES])
    assert [{k: r[k] for k in ("drag.cx", "frequency")} for r in pooled.rows] == points
    for p, a, b in zip(points, pooled.rows, serial.rows):
        _same(a, b)
        _same(a, run_point(p, base.to_flat(), duration=DURATION))
    # Faster tail beat -> faster robot; more drag -> slower robot.
    speed = pooled.column("cruise_speed").reshape(2, 2)
    assert speed[0, 1] > speed[0, 0] and speed[1, 0] < speed[0, 0]
    csv_path = write_sweep_csv(pooled, tmp_path / "sweep.csv")
    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == 4 and list(rows[0])[:2] == ["drag.cx", "frequency"]
    assert set(RESULT_COLUMNS) <= set(rows[0])
    assert float(rows[3]["cruise_speed"]) == pytest.approx(pooled.rows[3]["cruise_speed"], rel=1e-9)
    pngs = write_sweep_plots(pooled, tmp_path)
    assert [p.name for p in pngs] == [
        "cruise_speed.png",
        "strouhal.png",
        "froude_efficiency.png",
        "cost_of_transport.png",
        "mechanical_power.png",
    ]


def test_a_failing_point_is_reported_not_raised():
    # Past the motor's no-load frequency (2.667 Hz) is refused before anything runs ...
    with pytest.raises(AnalysisError, match="outside the motor curve"):
        sweep(["frequency=1:3:2"], duration=DURATION, workers=1, progress=False)
    # ... a point whose run fails is marked in its row.
    row = run_point({"frequency": 1.0}, load_parameters().to_flat(), duration=1.0)
    assert row["error"] and "too short" in row["error"]


@pytest.mark.slow
def test_sweep_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    base = load_parameters()
    with distributed.LocalCluster(
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",
        scheduler_kwargs={"dashboard": False},
        n_workers=2,
        threads_per_worker=1,
        processes=True,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        result = sweep(AXES[:1], duration=DURATION, scheduler=cluster.scheduler_address, progress=False)
        with distributed.Client(cluster) as client:
            again = sweep(AXES[:1], duration=DURATION, scheduler=client, progress=False)
        assert (
            main(
                [
                    "sweep",
                    "--param",
                    AXES[0],
                    "--duration",
                    str(DURATION),
                    "--transient",
                    "--out",
                    str(tmp_path / "d"),
                    "--scheduler",
                    cluster.scheduler_address,
                    "--no-progress",
                ]
            )
            == 0
        )
        with open(tmp_path / "d" / "sweep.csv") as handle:
            from_cli = list(csv.DictReader(handle))
    assert result.backend.startswith("dask")
    for p, a, b, c in zip(grid_points([parse_axis(AXES[0])]), result.rows, again.rows, from_cli):
        _same(a, b)
        _same(a, run_point(p, base.to_flat(), duration=DURATION))
        assert float(c["cruise_speed"]) == pytest.approx(a["cruise_speed"], rel=1e-9)


def test_cli_sweep(tmp_path, capsys):
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                "--param",
                "fin.spring_stiffness=5:10:3",
                "--out",
                str(out),
                "--duration",
                "6",
                "--transient",
                "--workers",
                "2",
                "--no-progress",
            ]
        )
        == 0
    )
    assert (out / "sweep.csv").is_file() and (out / "cruise_speed.png").is_file()
    assert "3 runs" in capsys.readouterr().out
    assert main(["sweep", "--param", "drag.cx=1:2", "--out", str(out)]) == 2
    assert (
        main(
            [
                "sweep",
                "--param",
                "drag.cx=1:2:2",
                "--out",
                str(out),
                "--scheduler",
                "tcp://127.0.0.1:1",
                "--scheduler-timeout",
                "1",
                "--duration",
                "2",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    if importlib.util.find_spec("distributed") is None:  # without the dask extra: what to install
        assert "--scheduler needs dask.distributed" in err, err
    else:
        assert "cannot reach the Dask scheduler" in err, err


def test_cli_sweep_with_tank_trials_over_frequency(tmp_path, capsys):
    """`ucika sweep --tank`: the trials' points over the model's curves against frequency."""
    from ucika_ros.analysis.batch import measure_trials, measured_points
    from ucika_ros.analysis.synthetic import synthetic_trajectory
    from ucika_ros.analysis.tank import write_tank_csv

    trials = tmp_path / "trials"
    trials.mkdir()
    for f, u in ((0.8, 0.15), (1.2, 0.22)):
        write_tank_csv(
            synthetic_trajectory(duration=8, rate=50, frequency=f, speed=u, tau=0.0), trials / f"t{f}.csv"
        )
    (trials / "empty.csv").write_text("")
    rows = measure_trials([trials / "t0.8.csv", trials / "t1.2.csv", trials / "empty.csv"])
    pts = measured_points(rows)
    assert np.allclose(pts["frequency"], [0.8, 1.2], rtol=2e-3) and np.allclose(
        pts["cruise_speed"], [0.15, 0.22], rtol=5e-3
    )
    assert "no header row" in rows[2]["error"]
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                "--param",
                "frequency=0.8:1.2:2",
                "--duration",
                "8",
                "--transient",
                "--workers",
                "1",
                "--out",
                str(out),
                "--tank",
                str(trials),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "empty.csv" in err
    assert (out / "cruise_speed.png").is_file()
    assert (
        main(
            [
                "sweep",
                "--param",
                "drag.cx=0.3:0.4:2",
                "--duration",
                "8",
                "--transient",
                "--workers",
                "1",
                "--out",
                str(tmp_path / "s2"),
                "--tank",
                str(trials / "t0.8.csv"),
            ]
        )
        == 0
    )
    assert "only against a first axis 'frequency'" in capsys.readouterr().err


def _end_worker(item):
    """Ends the worker process that runs it (a worker killed or out of memory)."""
    import os

    os._exit(3)


def test_the_parallel_back_end_bounds_its_workers_and_reports_a_dead_one():
    from ucika_ros.analysis.parallel import Backend, max_local_workers

    for workers in (0, max_local_workers() + 1):
        with pytest.raises(AnalysisError, match=f"--workers {workers}: give 1 to"):
            Backend(workers=workers)
    with pytest.raises(AnalysisError, match="--workers"):
        sweep(["drag.cx=0.3:0.5:2"], workers=max_local_workers() + 1, duration=1.0, progress=False)
    with Backend(workers=1) as serial:
        assert serial.name == "serial" and not serial.parallel
        assert list(serial.map(divmod, [7, 9], 4)) == [(0, (1, 3)), (1, (2, 1))]
    with Backend(workers=2) as pool:
        assert pool.parallel and pool.name == "process pool (2 workers)"
        assert dict(pool.map(divmod, [7, 9, 10], 4)) == {0: (1, 3), 1: (2, 1), 2: (2, 2)}
        with pytest.raises(AnalysisError, match="worker process ended abruptly"):
            list(pool.map(_end_worker, [1, 2]))
