"""Every bag the package writes places the robot from its own /robot_description, /tf and
/tf_static, read by readers that are not ours (rosbags, mcap_ros2), as Foxglove's 3D panel
would: an offline ``ucika simulate`` bag and the recorder's bag of ``ucika run``.

Each link's pose is chained from the tree's root (``world``) with scipy's rotations; M (the
base_link origin) must land on /odom's pose and F (the caudal fin's origin) on the fin
marker's first point, both computed by the model, not from the URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from ucika_ros.bag.offline import run_to_bag  # noqa: E402
from ucika_ros.model.parameters import DEFAULT_PROFILE, load_profile  # noqa: E402

TOPICS = ("/robot_description", "/tf", "/tf_static", "/odom", "/markers")


def _stamp(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def read_rosbags(bag: Path) -> dict[str, list]:
    """topic -> decoded messages (log order), by rosbags with the Jazzy type store."""
    out: dict[str, list] = {t: [] for t in TOPICS}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic in out]
        for connection, _, raw in reader.messages(connections=connections):
            out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    return out


def read_mcap_ros2(bag: Path) -> dict[str, list]:
    """topic -> decoded messages (log order), by mcap_ros2 from the schemas in the file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {t: [] for t in TOPICS}
    (path,) = sorted(bag.glob("*.mcap"))
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=list(TOPICS), log_time_order=True):
            out[channel.topic].append(msg)
    return out


def check_placed(topics: dict[str, list], every: int = 5) -> int:
    """Place every URDF link at every ``every``-th /odom stamp; returns the stamps checked."""
    (description,) = topics["/robot_description"]
    links = [link.get("name") for link in ET.fromstring(description.data).iter("link")]
    static = {t.child_frame_id: t for msg in topics["/tf_static"] for t in msg.transforms}
    by_stamp: dict[int, dict] = {}
    for msg in topics["/tf"]:
        for t in msg.transforms:
            by_stamp.setdefault(_stamp(t.header), {})[t.child_frame_id] = t
    fins = {_stamp(m.markers[2].header): m.markers[2].points[0] for m in topics["/markers"]}
    odoms = topics["/odom"]
    assert len(odoms) > 10 and static
    for odom in odoms[::every]:
        stamp = _stamp(odom.header)
        tree = {**static, **by_stamp[stamp]}

        def pose(frame: str, depth: int = 0):
            if frame == "world":
                return np.zeros(3), Rotation.identity()
            t = tree[frame]  # a KeyError: the link is not placed
            p, r = pose(t.header.frame_id, depth + 1)
            tr, q = t.transform.translation, t.transform.rotation
            return p + r.apply([tr.x, tr.y, tr.z]), r * Rotation.from_quat([q.x, q.y, q.z, q.w])

        placed = {link: pose(link) for link in links}
        assert set(placed) == set(links)
        m = odom.pose.pose.position
        assert placed["base_link"][0] == pytest.approx([m.x, m.y, 0.0], abs=1e-9)
        f = fins[stamp]
        assert placed["caudal_fin"][0][:2] == pytest.approx([f.x, f.y], abs=1e-9)
    return len(odoms[::every])


@pytest.fixture(scope="module")
def simulate_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("tf") / "simulate"
    run_to_bag(load_profile(DEFAULT_PROFILE), path, duration=2.0, bias=0.2, show_progress=False)
    return path


@pytest.mark.parametrize("read", [read_rosbags, read_mcap_ros2])
def test_a_simulate_bag_places_every_link(simulate_bag, read):
    assert check_placed(read(simulate_bag)) >= 20


@pytest.mark.parametrize("read", [read_rosbags, read_mcap_ros2])
def test_the_sample_bag_places_every_link(read):
    sample = Path(__file__).resolve().parents[1] / "bags" / "sample_paper_scenario"
    assert check_placed(read(sample), every=20) >= 40


@pytest.mark.ros
@pytest.mark.parametrize("read", [read_rosbags, read_mcap_ros2])
def test_a_ucika_run_bag_places_every_link(read, run_bag):
    topics = read(run_bag)
    assert check_placed(topics) >= 20
    assert len(topics["/tf_static"]) == 1


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    pytest.importorskip("rclpy")
    from ucika_ros.cli.main import main

    path = tmp_path_factory.mktemp("tfrun") / "run"
    assert main(["run", "--duration", "2.0", "--bag", str(path), "--no-progress"]) == 0
    return path
