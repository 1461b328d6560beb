"""BagWriter: rosbag2 Jazzy (metadata version 9) layout, MCAP contents, failure handling."""

from __future__ import annotations

import errno
import json
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from ucika_ros.bag import BagError, BagWriter, UnknownTypeError, open_bag, type_info
from ucika_ros.bag.codec import encode
from ucika_ros.bag.typedefs import DELIMITER, share_directory
from ucika_ros.bag.writer import (
    CUSTOM_DATA_PREFIX,
    PARAMETERS_ATTACHMENT,
    PARAMETERS_METADATA,
    PARAMETERS_PROFILE,
    _SafeFile,
)
from ucika_ros.model.parameters import ParameterError, Parameters, load_parameters, load_profile

ODOM = "nav_msgs/msg/Odometry"
JOINT = "sensor_msgs/msg/JointState"
RMW_NAMES = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "unknown", "best_available"},
    "durability": {"system_default", "transient_local", "volatile", "unknown", "best_available"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"},
}


def odom_cdr(i: int) -> bytes:
    return encode(
        ODOM,
        {
            "header": {"stamp": {"sec": i // 10, "nanosec": (i % 10) * 100_000_000}, "frame_id": "odom"},
            "child_frame_id": "base_link",
            "pose": {"pose": {"position": {"x": 0.01 * i, "y": -0.002 * i}, "orientation": {"w": 1.0}}},
        },
    )


def joint_cdr(i: int) -> bytes:
    return encode(
        JOINT,
        {
            "header": {"stamp": {"sec": i // 10, "nanosec": (i % 10) * 100_000_000}},
            "name": ["caudal_fin_joint"],
            "position": [0.1 * i],
            "velocity": [0.0],
            "effort": [],
        },
    )


def write_sample(path: Path, n: int = 200, params=None, **kwargs) -> Path:
    # The bag's message definitions are read from ROS's nav_msgs package (the ros extra).
    pytest.importorskip("nav_msgs", reason="the sample bag needs ROS's nav_msgs message definitions")
    with BagWriter(path, parameters=params, **kwargs) as bag:
        for i in range(n):
            t = i * 100_000_000
            bag.write("/odom", ODOM, odom_cdr(i), t, t)
            bag.write("/fin_angle", JOINT, joint_cdr(i), t + 1, t)
    return path


@pytest.fixture
def sample_bag(tmp_path) -> Path:
    return write_sample(tmp_path / "run1", params=Parameters.defaults())


# ----------------------------------------------------------------- metadata.yaml


def test_metadata_yaml_has_every_field_rosbag2_jazzy_reads(sample_bag):
    # rosbag2_storage/yaml.hpp (jazzy), convert<BagMetadata>::decode for version 9.
    root = yaml.safe_load((sample_bag / "metadata.yaml").read_text())
    assert list(root) == ["rosbag2_bagfile_information"]
    info = root["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["duration"] == {"nanoseconds": 199 * 100_000_000 + 1}
    assert info["starting_time"] == {"nanoseconds_since_epoch": 0}
    assert info["message_count"] == 400
    assert info["relative_file_paths"] == ["run1_0.mcap"]
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["files"] == [
        {
            "path": "run1_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": 0},
            "duration": {"nanoseconds": 199 * 100_000_000 + 1},
            "message_count": 400,
        }
    ]
    assert info["ros_distro"] == "jazzy"
    custom = info["custom_data"]
    assert isinstance(custom, dict) and all(
        isinstance(k, str) and isinstance(v, str) for k, v in custom.items()
    )
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == {"/odom", "/fin_angle"}
    for name, type_name in (("/odom", ODOM), ("/fin_angle", JOINT)):
        entry = topics[name]
        assert entry["message_count"] == 200
        meta = entry["topic_metadata"]
        assert set(meta) == {
            "name",
            "type",
            "serialization_format",
            "offered_qos_profiles",
            "type_description_hash",
        }
        assert meta["type"] == type_name and meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == type_info(type_name).type_hash
        assert meta["type_description_hash"].startswith("RIHS01_")
        # Version 9: a YAML sequence of QoS mappings with policy names (not numbers).
        qos = meta["offered_qos_profiles"]
        assert isinstance(qos, list) and len(qos) == 1
        profile = qos[0]
        for policy, names in RMW_NAMES.items():
            assert profile[policy] in names
        assert isinstance(profile["depth"], int)
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            assert set(profile[key]) == {"sec", "nsec"}
        assert profile["avoid_ros_namespace_conventions"] is False


def test_metadata_field_order_matches_rosbag2(sample_bag):
    info = yaml.safe_load((sample_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert list(info) == [
        "version",
        "storage_identifier",
        "duration",
        "starting_time",
        "message_count",
        "topics_with_message_count",
        "compression_format",
        "compression_mode",
        "relative_file_paths",
        "files",
        "custom_data",
        "ros_distro",
    ]


# ----------------------------------------------------------------- MCAP contents


def test_mcap_header_schemas_channels_chunks(sample_bag):
    with open(sample_bag / "run1_0.mcap", "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        assert header.profile == "ros2"
        assert header.library.startswith("ucika_ros ") and "mcap-python" in header.library
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {ODOM, JOINT}
        for name, schema in schemas.items():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == type_info(name).definition
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            schema = summary.schemas[channel.schema_id]
            assert channel.metadata["topic_type_hash"] == type_info(schema.name).type_hash
            qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert isinstance(qos, list) and qos[0]["history"] == "keep_last"
        assert summary.statistics.message_count == 400
        assert summary.statistics.channel_count == 2
        assert len(summary.chunk_indexes) >= 1
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        names = [m.name for m in reader.iter_metadata()]
        assert PARAMETERS_METADATA in names and "rosbag2" in names
        assert [a.name for a in reader.iter_attachments()] == [PARAMETERS_ATTACHMENT]
        times = [m.log_time for _, _, m in reader.iter_messages()]
        assert times == sorted(times) and len(times) == 400


def test_definition_is_laid_out_like_rosbag2():
    # rosbag2_cpp LocalMessageDefinitionSource: root text, then each dependency depth-first
    # (sorted per file, each once), after 80 '=' and 'MSG: <name as written>'.
    share = share_directory("geometry_msgs")
    std = share_directory("std_msgs")
    builtin = share_directory("builtin_interfaces")

    def text(root, name):
        return (root / "msg" / f"{name}.msg").read_text()

    expected = (
        text(share, "PoseStamped")
        + "\n"
        + DELIMITER
        + "MSG: geometry_msgs/Pose\n"
        + text(share, "Pose")
        + "\n"
        + DELIMITER
        + "MSG: geometry_msgs/Point\n"
        + text(share, "Point")
        + "\n"
        + DELIMITER
        + "MSG: geometry_msgs/Quaternion\n"
        + text(share, "Quaternion")
        + "\n"
        + DELIMITER
        + "MSG: std_msgs/Header\n"
        + text(std, "Header")
        + "\n"
        + DELIMITER
        + "MSG: builtin_interfaces/Time\n"
        + text(builtin, "Time")
    )
    assert type_info("geometry_msgs/msg/PoseStamped").definition == expected
    assert type_info("geometry_msgs/PoseStamped") == type_info("geometry_msgs/msg/PoseStamped")


def test_type_hash_comes_from_the_type_description_json():
    share = share_directory("nav_msgs")
    data = json.loads((share / "msg" / "Odometry.json").read_text())
    want = [h["hash_string"] for h in data["type_hashes"] if h["type_name"] == ODOM]
    assert type_info(ODOM).type_hash == want[0]


def test_rosbags_reads_directory_and_file_and_checks_hashes(sample_bag):
    pytest.importorskip("rosbags", reason="rosbags (the test extra) is the independent reader")
    from rosbags.highlevel import AnyReader

    for path in (sample_bag, sample_bag / "run1_0.mcap"):
        # AnyReader recomputes RIHS01 hashes from the stored definitions and compares them
        # with the bag's type_description_hash (it raises on a mismatch).
        with AnyReader([path]) as reader:
            conns = {c.topic: c for c in reader.connections}
            assert set(conns) == {"/odom", "/fin_angle"}
            assert conns["/odom"].msgtype == ODOM
            if path.is_dir():
                assert conns["/odom"].digest == type_info(ODOM).type_hash
                assert reader.typestore.hash_rihs01(ODOM) == type_info(ODOM).type_hash
            xs = [
                reader.deserialize(raw, c.msgtype).pose.pose.position.x
                for c, _, raw in reader.messages(connections=[conns["/odom"]])
            ]
            assert xs == pytest.approx([0.01 * i for i in range(200)])


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_mcap_ros2_reader_decodes_every_message(sample_bag):
    pytest.importorskip("mcap_ros2", reason="mcap_ros2 is the independent decoder")
    from mcap_ros2.reader import read_ros2_messages

    msgs = list(read_ros2_messages(str(sample_bag / "run1_0.mcap")))
    assert len(msgs) == 400
    fins = [m.ros_msg.position[0] for m in msgs if m.channel.topic == "/fin_angle"]
    assert fins == pytest.approx([0.1 * i for i in range(200)])


def test_parameters_are_stored_three_ways(tmp_path):
    params = Parameters.defaults().replace({"body.mass": 4.5, "integrator.method": "rkf45_fixed"})
    bag = open_bag(write_sample(tmp_path / "p", n=3, params=params))
    assert bag.parameters == params.to_flat()
    assert "body:" in bag.parameters_yaml and "ros__parameters" in bag.parameters_yaml
    assert bag.custom_data[CUSTOM_DATA_PREFIX + "body.mass"] == "4.5"
    assert bag.custom_data[CUSTOM_DATA_PREFIX + "integrator.method"] == "rkf45_fixed"
    with open(tmp_path / "p" / "p_0.mcap", "rb") as fh:
        record = next(m for m in make_reader(fh).iter_metadata() if m.name == PARAMETERS_METADATA)
    assert record.metadata["body.mass"] == "4.5"


def test_the_parameters_carry_the_profile_they_were_built_on(tmp_path):
    """A profile's set (Parameters.profile) or a flat set with ``profile=``: the params file in
    the bag names it (and loads back to the same set with the same label), custom_data too;
    a set without one names none."""
    paper = load_profile("paper")
    for name, params, profile in (("labelled", paper, None), ("flat", paper.to_flat(), "paper")):
        with BagWriter(tmp_path / name) as writer:
            writer.set_parameters(params, profile=profile)
            writer.write("/odom", ODOM, odom_cdr(0), 0, 0)
        bag = open_bag(tmp_path / name)
        assert bag.parameters_profile == "paper" == writer.profile
        assert bag.custom_data[PARAMETERS_PROFILE] == "paper"
        (tmp_path / f"{name}.yaml").write_text(bag.parameters_yaml)
        back = load_parameters(tmp_path / f"{name}.yaml")
        assert back.profile == "paper" and back.to_flat() == paper.to_flat()
    bag = open_bag(write_sample(tmp_path / "none", n=2, params=Parameters.defaults()))
    assert bag.parameters_profile is None and PARAMETERS_PROFILE not in bag.custom_data
    with BagWriter(tmp_path / "bad") as writer:
        with pytest.raises(ParameterError, match="unknown profile"):
            writer.set_parameters(paper, profile="tuna")
        assert writer.parameters == {} and writer.profile is None  # nothing stored


def test_the_profile_is_read_from_custom_data_and_only_a_shipped_one(tmp_path):
    """A bag whose params file names no profile falls back to custom_data; a label that is
    not a shipped profile (hostile or from elsewhere) is not passed on."""
    for label, want in (("physical", "physical"), ("tuna\nbody.mass: 9", None), ("", None)):
        path = tmp_path / f"b{len(label)}"
        with BagWriter(path, parameters=Parameters.defaults()) as writer:
            writer.set_custom_data(PARAMETERS_PROFILE, label)
            writer.write("/odom", ODOM, odom_cdr(0), 0, 0)
        assert open_bag(path).parameters_profile == want, label


# ----------------------------------------------------------------- failures


def test_refuses_to_overwrite(sample_bag):
    with pytest.raises(BagError, match="already exists"):
        BagWriter(sample_bag)


def test_unwritable_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(BagError, match="cannot create bag"):
        BagWriter(blocker / "bag")


def test_unknown_type_is_refused(tmp_path):
    with BagWriter(tmp_path / "u") as bag:
        with pytest.raises(UnknownTypeError, match="unknown message type 'nosuch_msgs/msg/Thing'"):
            bag.write("/x", "nosuch_msgs/msg/Thing", b"\x00\x01\x00\x00", 0)
        with pytest.raises(BagError, match="package/msg/Name"):
            bag.add_topic("/y", "not a type")


def test_a_topic_keeps_one_type(tmp_path):
    with BagWriter(tmp_path / "t") as bag:
        bag.write("/odom", ODOM, odom_cdr(0), 0)
        with pytest.raises(BagError, match="already recorded as"):
            bag.write("/odom", JOINT, joint_cdr(0), 1)


def test_chunks_reach_the_file_while_recording(tmp_path):
    # A recorder killed mid-run loses at most the chunk in progress.
    bag = BagWriter(tmp_path / "live", chunk_size=4096)
    for i in range(300):
        bag.write("/odom", ODOM, odom_cdr(i), i * 1000)
    snapshot = tmp_path / "killed.mcap"
    snapshot.write_bytes((tmp_path / "live" / "live_0.mcap").read_bytes())
    bag.close()
    crashed = open_bag(snapshot)
    assert crashed.recovered
    assert 250 <= crashed.message_count < 300
    assert "summary is missing" in crashed.notes[0]
    assert f"recovered {crashed.message_count} messages" in crashed.notes[0]
    bag.flush()  # closed: a no-op


def test_flush_ends_the_chunk(tmp_path):
    bag = BagWriter(tmp_path / "f")
    for i in range(5):
        bag.write("/odom", ODOM, odom_cdr(i), i)
    bag.flush()
    snapshot = tmp_path / "f.mcap"
    snapshot.write_bytes((tmp_path / "f" / "f_0.mcap").read_bytes())
    bag.close()
    assert open_bag(snapshot).message_count == 5


def test_disk_full_keeps_what_was_written_readable(tmp_path, monkeypatch):
    budget = {"bytes": 6000}
    real = _SafeFile._os_write

    def limited(self, fd, data):
        if budget["bytes"] < len(data):
            raise OSError(errno.ENOSPC, "No space left on device")
        budget["bytes"] -= len(data)
        return real(self, fd, data)

    monkeypatch.setattr(_SafeFile, "_os_write", limited)
    bag = BagWriter(tmp_path / "full", chunk_size=1024)
    with pytest.raises(BagError, match=r"the disk is full.*can be read.*ucika bag repair"):
        for i in range(10_000):
            bag.write("/odom", ODOM, odom_cdr(i), i * 1000)
    monkeypatch.setattr(_SafeFile, "_os_write", real)
    assert not (tmp_path / "full" / "metadata.yaml").exists()
    salvaged = open_bag(tmp_path / "full")
    assert salvaged.recovered and salvaged.message_count > 0
    assert any("no metadata.yaml" in n for n in salvaged.notes)
    values = [m.pose.pose.position.x for _, m in salvaged.decoded("/odom")]
    assert values == pytest.approx([0.01 * i for i in range(len(values))])


def test_write_after_close_is_refused(sample_bag, tmp_path):
    bag = BagWriter(tmp_path / "c")
    bag.close()
    bag.close()
    with pytest.raises(BagError, match="closed"):
        bag.write("/odom", ODOM, odom_cdr(0), 0)
    assert (tmp_path / "c" / "metadata.yaml").exists()


def test_empty_bag_is_valid(tmp_path):
    with BagWriter(tmp_path / "e"):
        pass
    info = yaml.safe_load((tmp_path / "e" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 0 and info["topics_with_message_count"] == []
    assert open_bag(tmp_path / "e").message_count == 0


def test_ament_index_lookup_works_with_and_without_prefix(monkeypatch):
    share_directory.cache_clear()
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    assert share_directory("nav_msgs") == Path(sys.prefix) / "share" / "nav_msgs"
    share_directory.cache_clear()
    monkeypatch.setenv("AMENT_PREFIX_PATH", sys.prefix)
    assert (share_directory("nav_msgs") / "msg" / "Odometry.msg").is_file()
    assert share_directory("nosuch_msgs") is None
    share_directory.cache_clear()


def test_a_batch_with_any_time_not_an_integer_is_refused_whole(tmp_path):
    """write_batch (and write_sequence) checked only the smallest and largest log time: a
    float between them reached the file's integer fields. Every log and publish time is
    checked, and nothing of a refused batch is written."""
    data = encode("std_msgs/msg/Float64", {"data": 1.0})
    with BagWriter(tmp_path / "b") as bag:
        handle = bag.channel("/x", "std_msgs/msg/Float64")
        for log, publish in (([1, 2.5, 3], [1, 2, 3]), ([1, 2, 3], [1, 2.0, 3])):
            with pytest.raises(BagError, match="integers"):
                bag.write_batch([handle] * 3, [data] * 3, log, publish)
        with pytest.raises(BagError, match="integers"):
            bag.write_sequence([handle] * 3, [data] * 3, [1, 2.5, 3])
        bag.write_batch([handle] * 2, [data] * 2, [1, 2], [1, 2])
    assert [m.log_time for m in open_bag(tmp_path / "b").messages("/x")] == [1, 2]
