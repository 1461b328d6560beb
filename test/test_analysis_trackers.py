"""DeepLabCut and SLEAP exports (analysis/trackers.py), written the way those tools write them:
DeepLabCut's frame of (scorer, bodyparts, coords) columns through pandas' to_csv and
to_hdf(key="df_with_missing", format="table"); SLEAP's analysis HDF5 (transposed, MATLAB
order) through h5py and its analysis CSV (track, frame_idx, instance.score, NODE.x, ...)."""

from pathlib import Path

import numpy as np
import pytest

from ucika_ros.analysis.errors import TankDataError
from ucika_ros.analysis.metrics import compute_metrics
from ucika_ros.analysis.synthetic import MARKER_OFFSETS, clip, synthetic_trajectory, write_markers_file
from ucika_ros.analysis.tank import load_tank
from ucika_ros.cli.main import main

h5py = pytest.importorskip("h5py", reason="the tracking extra (h5py) reads .h5 tracks")
pd = pytest.importorskip("pandas", reason="pandas writes DeepLabCut files as DeepLabCut does")

POINT = -MARKER_OFFSETS[2] / (MARKER_OFFSETS[0] - MARKER_OFFSETS[2])
PARTS = ["snout", "eye", "peduncle", "fin_tip"]  # markers 0..3 of write_markers_file
FPS = 50.0
SCORER = "DLC_resnet50_fishDec1shuffle1_200000"
COMMON = dict(fps=FPS, scale_from="0:1=0.12", point=POINT)


@pytest.fixture(scope="module")
def track(tmp_path_factory):
    """A 7 s mid-swim clip as a markers file, and its pixel block [frames, 8] and scores."""
    folder = tmp_path_factory.mktemp("tracks")
    full = synthetic_trajectory(
        duration=45, rate=FPS, frequency=0.8, tau=5.0, speed=0.25, lateral=0.015, yaw=0.08
    )
    part = clip(full, 30.0, 37.0)
    path = write_markers_file(part, folder / "raw.txt", scale=0.0005, noise_px=0.5, seed=2)
    block = np.loadtxt(path, delimiter=",")
    scores = np.random.default_rng(1).uniform(0.9, 1.0, (block.shape[0], len(PARTS)))
    return folder, path, block, scores


def _dlc_frame(block, scores):
    cols = pd.MultiIndex.from_product(
        [[SCORER], PARTS, ["x", "y", "likelihood"]], names=["scorer", "bodyparts", "coords"]
    )
    data = np.column_stack(
        [np.column_stack([block[:, 2 * k], block[:, 2 * k + 1], scores[:, k]]) for k in range(len(PARTS))]
    )
    return pd.DataFrame(data, columns=cols)


def _sleap_h5(path, block, scores, extra_track=False):
    n = block.shape[0]
    locations = np.full((n, len(PARTS), 2, 2 if extra_track else 1), np.nan)  # frames x nodes x 2 x tracks
    for k in range(len(PARTS)):
        locations[:, k, 0, 0] = block[:, 2 * k]
        locations[:, k, 1, 0] = block[:, 2 * k + 1]
    point_scores = np.full((n, len(PARTS), locations.shape[3]), np.nan)
    point_scores[..., 0] = scores
    occupancy = np.zeros((locations.shape[3], n), dtype=np.uint8)
    occupancy[0] = 1
    if extra_track:
        locations[:, :, :, 1] = locations[:, :, :, 0] + 50.0
        occupancy[1] = 1
    data = dict(
        track_names=[np.bytes_(f"track_{i}") for i in range(locations.shape[3])],
        node_names=[np.bytes_(p) for p in PARTS],
        tracks=locations,
        track_occupancy=occupancy,
        point_scores=point_scores,
        instance_scores=np.ones((n, locations.shape[3])),
    )
    with h5py.File(path, "w") as f:  # transposed, as SLEAP writes for MATLAB
        for key, val in data.items():
            if isinstance(val, np.ndarray):
                f.create_dataset(key, data=np.transpose(val), compression="gzip", compression_opts=9)
            else:
                f.create_dataset(key, data=val)
    return path


def _sleap_csv(path, block, scores, drop=()):
    cols = ["track", "frame_idx", "instance.score"] + [f"{p}.{c}" for p in PARTS for c in ("x", "y", "score")]
    rows = []
    for i in range(block.shape[0]):
        if i in drop:
            continue  # SLEAP writes no row for a frame without an instance
        row = ["track_0", i, 0.95]
        for k in range(len(PARTS)):
            row += [block[i, 2 * k], block[i, 2 * k + 1], scores[i, k]]
        rows.append(row)
    pd.DataFrame(rows, columns=cols).to_csv(path, index=False)
    return path


def _metrics(traj):
    return compute_metrics(traj, periods=5, min_periods=2).quantities()


def test_every_reader_gives_the_markers_numbers(track):
    folder, raw, block, scores = track
    reference = _metrics(load_tank(raw, format="markers", head=0, tail=2, tip=3, y_down=True, **COMMON))
    frame = _dlc_frame(block, scores)
    frame.to_csv(folder / "dlc.csv")
    frame.to_hdf(folder / "dlc.h5", key="df_with_missing", format="table", mode="w")
    files = {
        "dlc.csv": folder / "dlc.csv",
        "dlc.h5": folder / "dlc.h5",
        "sleap.h5": _sleap_h5(folder / "fish.analysis.h5", block, scores),
        "sleap.csv": _sleap_csv(folder / "fish.analysis.csv", block, scores),
    }
    named = dict(head="snout", tail="peduncle", tip="fin_tip", **COMMON)
    for label, path in files.items():
        traj = load_tank(path, **named)  # the format found by content
        assert traj.meta["format"] == label.split(".")[0]
        got = _metrics(traj)
        for key, value in reference.items():
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), (label, key)
    # Body parts named in --scale-from too, and indices still work.
    again = _metrics(
        load_tank(files["dlc.csv"], fps=FPS, head=0, tail=2, tip=3, scale_from="snout:eye=0.12", point=POINT)
    )
    assert again["cruise_speed"] == pytest.approx(reference["cruise_speed"], rel=1e-9)


def test_low_likelihood_points_are_lost_frames(track):
    folder, raw, block, scores = track
    low = scores.copy()
    low[100:104, 0] = 0.1  # the snout lost for four frames
    _dlc_frame(block, low).to_csv(folder / "low.csv")
    traj = load_tank(folder / "low.csv", head="snout", tail="peduncle", tip="fin_tip", **COMMON)
    assert traj.meta["low_score_frames"] == 4
    assert any("4 of" in w and "below 0.6" in w for w in traj.meta["warnings"])
    kept = load_tank(folder / "low.csv", head="snout", tail="peduncle", likelihood=0.05, **COMMON)
    assert kept.meta["low_score_frames"] == 0
    # SLEAP: a frame without a row, and a missing point (NaN), are lost frames too.
    path = _sleap_csv(folder / "gap.csv", block, scores, drop=(50, 51))
    gap = load_tank(path, format="sleap", head="snout", tail="peduncle", **COMMON)
    ref = _metrics(load_tank(raw, format="markers", head=0, tail=2, y_down=True, **COMMON))
    assert _metrics(gap)["cruise_speed"] == pytest.approx(ref["cruise_speed"], rel=2e-3)


def test_names_tracks_and_mistakes_are_told(track):
    folder, raw, block, scores = track
    path = folder / "dlc.csv"
    _dlc_frame(block, scores).to_csv(path)
    with pytest.raises(TankDataError, match="no marker of that name.*snout, eye, peduncle, fin_tip"):
        load_tank(path, head="nose", tail="peduncle", **COMMON)
    with pytest.raises(TankDataError, match="--head NAME --tail NAME"):
        load_tank(path, **COMMON)
    with pytest.raises(TankDataError, match="--tip names the head"):
        load_tank(path, head="snout", tail="peduncle", tip="snout", **COMMON)
    with pytest.raises(TankDataError, match="--fps"):
        load_tank(path, head="snout", tail="peduncle", scale_from="0:1=0.12")
    # Two SLEAP tracks: one must be named (the error names them); track= picks it.
    two = _sleap_h5(folder / "two.analysis.h5", block, scores, extra_track=True)
    with pytest.raises(TankDataError, match=r"2 tracks \(track_0, track_1\): say which with --track NAME"):
        load_tank(two, head="snout", tail="peduncle", **COMMON)
    with pytest.raises(TankDataError, match="no track 'nope'.*track_0, track_1"):
        load_tank(two, head="snout", tail="peduncle", track="nope", **COMMON)
    # The formats' errors before this reader: named, not a traceback.
    with pytest.raises(TankDataError, match="--format dlc"):
        load_tank(path, format="pose")
    with pytest.raises(TankDataError, match="--format sleap"):
        load_tank(
            folder / "fish.analysis.csv"
            if (folder / "fish.analysis.csv").exists()
            else _sleap_csv(folder / "s.csv", block, scores),
            format="pose",
        )
    bad = folder / "bad.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 64)
    with pytest.raises(TankDataError):
        load_tank(bad, head="snout", tail="peduncle", **COMMON)


def test_cli_compare_reads_a_deeplabcut_h5(track, tmp_path, capsys):
    folder, raw, block, scores = track
    path = folder / "cli.h5"
    _dlc_frame(block, scores).to_hdf(path, key="df_with_missing", format="table", mode="w")
    code = main(
        [
            "compare",
            "--model",
            "calibrated",
            "--tank",
            str(path),
            "--report",
            str(tmp_path / "r"),
            "--fps",
            "50",
            "--head",
            "snout",
            "--tail",
            "peduncle",
            "--tip",
            "fin_tip",
            "--scale-from",
            "snout:eye=0.12",
            "--point",
            str(POINT),
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "r" / "report.md").is_file()
    assert Path(tmp_path / "r" / "metrics.json").read_text().count('"dlc"') >= 1


def _dlc_multi_frame(block, scores, individuals=("fish1", "fish2")):
    """A multi-animal DeepLabCut frame: (scorer, individuals, bodyparts, coords) columns; the
    second animal swims 80 px beside the first."""
    cols = pd.MultiIndex.from_product(
        [[SCORER], list(individuals), PARTS, ["x", "y", "likelihood"]],
        names=["scorer", "individuals", "bodyparts", "coords"],
    )
    data = []
    for a in range(len(individuals)):
        for k in range(len(PARTS)):
            data += [block[:, 2 * k] + 80.0 * a, block[:, 2 * k + 1], scores[:, k]]
    return pd.DataFrame(np.column_stack(data), columns=cols)


def _sleap_two_tracks_csv(path, block, scores):
    """A SLEAP analysis CSV of two tracks: one row per instance, the tracks interleaved."""
    cols = ["track", "frame_idx", "instance.score"] + [f"{p}.{c}" for p in PARTS for c in ("x", "y", "score")]
    rows = []
    for i in range(block.shape[0]):
        for name, shift in (("track_0", 0.0), ("track_1", 80.0)):
            row = [name, i, 0.95]
            for k in range(len(PARTS)):
                row += [block[i, 2 * k] + shift, block[i, 2 * k + 1], scores[i, k]]
            rows.append(row)
    pd.DataFrame(rows, columns=cols).to_csv(path, index=False)
    return path


def test_one_animal_of_a_multi_animal_file_is_chosen_by_name(track):
    """DeepLabCut's 'individuals' header row and SLEAP's tracks: the animal named is read (the
    same numbers as the markers file); none named, or a wrong name, is an error naming them."""
    folder, raw, block, scores = track
    reference = _metrics(load_tank(raw, format="markers", head=0, tail=2, tip=3, y_down=True, **COMMON))
    frame = _dlc_multi_frame(block, scores)
    frame.to_csv(folder / "ma.csv")
    frame.to_hdf(folder / "ma.h5", key="df_with_missing", format="table", mode="w")
    sleap_csv = _sleap_two_tracks_csv(folder / "two.analysis.csv", block, scores)
    sleap_h5 = _sleap_h5(folder / "two_tracks.analysis.h5", block, scores, extra_track=True)
    named = dict(head="snout", tail="peduncle", tip="fin_tip", **COMMON)
    for path, option, first in (
        (folder / "ma.csv", "individual", "fish1"),
        (folder / "ma.h5", "individual", "fish1"),
        (sleap_csv, "track", "track_0"),
        (sleap_h5, "track", "track_0"),
    ):
        got = _metrics(load_tank(path, **named, **{option: first}))
        for key, value in reference.items():
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), (path.name, key)
        choices = "fish1, fish2" if option == "individual" else "track_0, track_1"
        with pytest.raises(TankDataError, match=f"2 {option[:5]}.*{choices}.*--{option} NAME"):
            load_tank(path, **named)
        with pytest.raises(TankDataError, match=f"no {option} 'nemo'.*{choices}"):
            load_tank(path, **named, **{option: "nemo"})
    # The other animal is another track: 80 px to the side, the same speed.
    second = _metrics(load_tank(folder / "ma.csv", individual="fish2", **named))
    assert second["cruise_speed"] == pytest.approx(reference["cruise_speed"], rel=1e-9)
    # An option of the other tool is named as not applying.
    with pytest.raises(TankDataError, match="--track do not apply"):
        load_tank(folder / "ma.csv", track="track_0", **named)
    with pytest.raises(TankDataError, match="a single-animal DeepLabCut file has no individuals"):
        _dlc_frame(block, scores).to_csv(folder / "single.csv")
        load_tank(folder / "single.csv", individual="fish1", **named)


@pytest.mark.parametrize("option,value", [("--individual", "fish2"), ("--track", "track_1")])
def test_cli_reads_one_animal_of_a_multi_animal_file(track, tmp_path, capsys, option, value):
    folder, raw, block, scores = track
    if option == "--individual":
        path = tmp_path / "ma.csv"
        _dlc_multi_frame(block, scores).to_csv(path)
    else:
        path = _sleap_two_tracks_csv(tmp_path / "two.analysis.csv", block, scores)
    args = ["compare", "--model", "calibrated", "--tank", str(path), "--report", str(tmp_path / "r")]
    args += ["--fps", "50", "--head", "snout", "--tail", "peduncle", "--tip", "fin_tip"]
    args += ["--scale-from", "snout:eye=0.12", "--point", str(POINT)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"say which with {option} NAME" in err and len(err.strip().splitlines()) == 1, err
    assert main(args + [option, value]) == 0, capsys.readouterr().err
    assert (tmp_path / "r" / "report.md").is_file()
