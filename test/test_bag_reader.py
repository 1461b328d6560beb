"""Reading bags: directory or file, damaged and odd inputs, repair."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from test_bag_writer import JOINT, ODOM, joint_cdr, odom_cdr, write_sample

from ucika_ros.bag import BagError, BagWriter, open_bag, repair
from ucika_ros.model.parameters import Parameters


@pytest.fixture
def bag_dir(tmp_path) -> Path:
    # Small chunks: many of them, so cuts and damage hit chunk boundaries and interiors.
    return write_sample(tmp_path / "run", n=300, params=Parameters.defaults(), chunk_size=4000)


def mcap_of(bag_dir: Path) -> Path:
    return bag_dir / f"{bag_dir.name}_0.mcap"


def test_directory_and_file_read_the_same(bag_dir):
    a, b = open_bag(bag_dir), open_bag(mcap_of(bag_dir))
    assert a.message_count == b.message_count == 600
    assert a.notes == [] and b.notes == []
    assert [(m.topic, m.log_time) for m in a.messages()] == [(m.topic, m.log_time) for m in b.messages()]
    assert {t.name: (t.type, t.message_count) for t in a.topics.values()} == {
        "/odom": (ODOM, 300),
        "/fin_angle": (JOINT, 300),
    }
    assert a.ros_distro == b.ros_distro == "jazzy"  # the file's copy of metadata.yaml
    assert b.parameters == a.parameters == Parameters.defaults().to_flat()
    assert a.start_ns == 0 and a.end_ns == 299 * 100_000_000 + 1
    assert "zstd" in a.compression


def test_decoded_values_and_topic_lookup(bag_dir):
    bag = open_bag(bag_dir)
    xs = [msg.pose.pose.position.x for _, msg in bag.decoded("odom")]  # without the slash
    assert xs == pytest.approx([0.01 * i for i in range(300)])
    raw = next(bag.messages("/fin_angle"))
    assert raw.type == JOINT and raw.data == joint_cdr(0) and raw.publish_time == 0
    with pytest.raises(BagError, match=r"has no topic '/nope' \(topics: /fin_angle, /odom\)"):
        bag.topic("/nope")


def test_missing_path(tmp_path):
    with pytest.raises(BagError, match="no such file or directory"):
        open_bag(tmp_path / "absent")


def test_directory_without_metadata_reads_its_only_mcap(bag_dir):
    (bag_dir / "metadata.yaml").unlink()
    bag = open_bag(bag_dir)
    assert bag.message_count == 600
    assert bag.notes == [
        f"'{bag_dir}' has no metadata.yaml; reading its only MCAP file '{bag_dir.name}_0.mcap'"
    ]


def test_directory_without_bag_files(tmp_path, bag_dir):
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="not a bag: it has no metadata.yaml and no .mcap"):
        open_bag(tmp_path / "empty")
    (bag_dir / "metadata.yaml").unlink()
    shutil.copy(mcap_of(bag_dir), bag_dir / "other.mcap")
    with pytest.raises(BagError, match="2 .mcap files; name one of them"):
        open_bag(bag_dir)


@pytest.mark.parametrize("fraction", [0.999, 0.75, 0.5, 0.25, 0.05])
def test_truncated_file_recovers_complete_chunks(bag_dir, tmp_path, fraction):
    data = mcap_of(bag_dir).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    bag = open_bag(cut)
    assert bag.recovered
    assert 0 <= bag.message_count <= 600
    assert bag.notes == [
        f"'cut.mcap' is cut short or was not closed: its summary is missing; "
        f"recovered {bag.message_count} messages"
    ]
    if fraction > 0.5:
        assert bag.message_count > 250
    # What is recovered is the beginning of the run, intact.
    xs = [m.pose.pose.position.x for _, m in bag.decoded("/odom")] if bag.message_count else []
    assert xs == pytest.approx([0.01 * i for i in range(len(xs))])


def test_cut_inside_the_magic_or_empty_file(tmp_path, bag_dir):
    data = mcap_of(bag_dir).read_bytes()
    (tmp_path / "a.mcap").write_bytes(data[:5])
    with pytest.raises(BagError, match="not an MCAP file"):
        open_bag(tmp_path / "a.mcap")
    (tmp_path / "b.mcap").write_bytes(b"")
    with pytest.raises(BagError, match=r"is empty \(0 bytes\)"):
        open_bag(tmp_path / "b.mcap")
    (tmp_path / "c.mcap").write_bytes(b"hello, this is not a bag at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        open_bag(tmp_path / "c.mcap")
    (tmp_path / "d.mcap").write_bytes(data[:8])  # magic only
    bag = open_bag(tmp_path / "d.mcap")
    assert bag.message_count == 0 and "recovered 0 messages" in bag.notes[0]


def _damage_chunk(path: Path, index: int) -> None:
    with open(path, "rb") as fh:
        chunk = make_reader(fh).get_summary().chunk_indexes[index]
    data = bytearray(path.read_bytes())
    start = chunk.chunk_start_offset + chunk.chunk_length - 40
    for k in range(start, start + 20):
        data[k] ^= 0x5A
    path.write_bytes(bytes(data))


def test_damaged_chunk_is_reported_and_repair_skips_it(bag_dir, tmp_path):
    _damage_chunk(mcap_of(bag_dir), 2)
    bag = open_bag(bag_dir)  # the summary is intact
    with pytest.raises(BagError, match=r"is damaged .*'ucika bag repair' keeps the readable"):
        list(bag.messages())
    report = repair(bag_dir, tmp_path / "fixed")
    assert report.output == tmp_path / "fixed"
    assert 0 < report.messages < 600
    assert any("skipped 1 damaged chunk" in n for n in report.notes)
    fixed = open_bag(tmp_path / "fixed")
    assert not fixed.recovered and fixed.notes == []
    assert len(list(fixed.messages())) == report.messages
    assert fixed.parameters == Parameters.defaults().to_flat()


def test_repair_in_place_of_a_killed_recording(bag_dir):
    data = mcap_of(bag_dir).read_bytes()
    mcap_of(bag_dir).write_bytes(data[: len(data) * 2 // 3])
    (bag_dir / "metadata.yaml").unlink()
    report = repair(bag_dir)
    assert report.output == bag_dir
    assert [p.name for p in report.backup] == [f"{bag_dir.name}_0.mcap.bak"]
    bag = open_bag(bag_dir)
    assert bag.notes == [] and not bag.recovered
    assert bag.message_count == report.messages > 300
    info = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == report.messages
    assert info["relative_file_paths"] == [f"{bag_dir.name}_0.mcap"]
    assert info["custom_data"]["ucika_ros.parameters.body.mass"] == "4.12"
    pytest.importorskip("rosbags", reason="rosbags (the test extra) is the independent reader")
    from rosbags.highlevel import AnyReader

    with AnyReader([bag_dir]) as reader:
        assert sum(1 for _ in reader.messages()) == report.messages
    # Twice: the old files are kept under new names.
    again = repair(bag_dir)
    assert [p.name for p in again.backup] == [f"{bag_dir.name}_0.mcap.bak1", "metadata.yaml.bak"]


def test_repair_of_a_lone_file(bag_dir, tmp_path):
    lone = tmp_path / "lone.mcap"
    lone.write_bytes(mcap_of(bag_dir).read_bytes()[:-100])
    report = repair(lone)
    assert report.output == tmp_path / "lone_repaired"
    assert open_bag(report.output).message_count == report.messages
    with pytest.raises(BagError, match="already exists"):
        repair(lone)


def test_empty_bag(tmp_path):
    with BagWriter(tmp_path / "e"):
        pass
    bag = open_bag(tmp_path / "e")
    assert bag.message_count == 0 and bag.topics == {}
    with pytest.raises(BagError, match="holds no messages"):
        bag.require_messages()


def test_unknown_type_without_definition(tmp_path):
    with BagWriter(tmp_path / "u") as writer:
        writer.add_raw_topic("/thing", "nosuch_msgs/msg/Thing", "", b"", "", [])
        writer.write("/thing", "nosuch_msgs/msg/Thing", b"\x00\x01\x00\x00\x01\x00\x00\x00", 5)
    bag = open_bag(tmp_path / "u")
    assert bag.topics["/thing"].type == "nosuch_msgs/msg/Thing"
    assert len(list(bag.messages())) == 1  # raw bytes are fine
    with pytest.raises(
        BagError,
        match=r"cannot decode type 'nosuch_msgs/msg/Thing'.*"
        r"stores no ros2msg definition",
    ):
        list(bag.decoded())


def test_undecodable_message(tmp_path):
    with BagWriter(tmp_path / "x") as writer:
        writer.write("/odom", ODOM, b"\x00\x01\x00\x00\x01", 5)  # far too short
    with pytest.raises(BagError, match=r"cannot be decoded as nav_msgs/msg/Odometry"):
        list(open_bag(tmp_path / "x").decoded())


def test_bad_metadata_yaml(bag_dir):
    meta = bag_dir / "metadata.yaml"
    text = meta.read_text()
    meta.write_text("rosbag2_bagfile_information: [unclosed")
    with pytest.raises(BagError, match="not valid YAML"):
        open_bag(bag_dir)
    meta.write_text("just a string")
    with pytest.raises(BagError, match="no 'rosbag2_bagfile_information'"):
        open_bag(bag_dir)
    meta.write_text(text.replace("storage_identifier: mcap", "storage_identifier: sqlite3"))
    with pytest.raises(BagError, match="uses storage 'sqlite3'"):
        open_bag(bag_dir)
    meta.write_text(text.replace("- run_0.mcap", "- gone_0.mcap"))
    with pytest.raises(BagError, match="lists 'gone_0.mcap', which is missing"):
        open_bag(bag_dir)
    meta.write_text(text.replace("message_count: 600", "message_count: 601", 1))
    assert "metadata.yaml lists 601 messages but the MCAP data holds 600" in open_bag(bag_dir).notes[0]


def test_unchunked_file_like_rosbag2_fastwrite(tmp_path):
    from mcap.writer import Writer

    from ucika_ros.bag import type_info

    path = tmp_path / "fast.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh, use_chunking=False)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(ODOM, "ros2msg", type_info(ODOM).definition.encode())
        channel = writer.register_channel("/odom", "cdr", schema, {})
        for i in range(10):
            writer.add_message(channel, i, odom_cdr(i), i)
        writer.finish()
    bag = open_bag(path)
    assert bag.message_count == 10 and bag.notes == []
    assert len(list(bag.decoded("/odom"))) == 10
    report = repair(path)
    assert report.messages == 10
    assert open_bag(report.output).message_count == 10


def test_decoded_messages_are_mcap_ros2s_whatever_their_layout(tmp_path):
    # Bag.decoded builds the messages of a topic's first layout from numpy columns: each
    # equals mcap_ros2's decoding of its bytes, of the same classes, in the bag's order,
    # also across blocks (reader._DECODE_BLOCK) and where a message changes layout (a
    # longer frame_id, a second joint): those go through mcap_ros2 itself.
    from ucika_ros.bag import reader
    from ucika_ros.bag.codec import encode
    from ucika_ros.bag.columns import MessageBuilder

    def odom(i, frame="odom"):
        return encode(
            ODOM,
            {
                "header": {"stamp": {"sec": i, "nanosec": 7 * i}, "frame_id": frame},
                "pose": {"pose": {"position": {"x": 0.5 * i - 3.0, "y": -(2.0**-40) * i}}},
                "twist": {"covariance": [float(k) * i for k in range(36)]},
            },
        )

    def joints(i, names=("a",)):
        return encode(JOINT, {"name": list(names), "position": [0.1 * i] * len(names), "effort": []})

    odd = {7, 1500, 2047, 2048}
    with BagWriter(tmp_path / "b", chunk_size=20_000) as writer:
        for i in range(2500):
            writer.write("/odom", ODOM, odom(i, "world" if i in odd else "odom"), 2 * i)
            writer.write("/fin_angle", JOINT, joints(i, ("a", "b") if i in odd else ("a",)), 2 * i + 1)
    bag = open_bag(tmp_path / "b")
    slow = {topic: bag.decoder(topic) for topic in bag.topics}
    pairs = list(bag.decoded())
    assert len(pairs) == 5000 and [raw.log_time for raw, _ in pairs] == list(range(5000))
    for raw, msg in pairs:
        expected = slow[raw.topic](raw.data)
        assert type(msg) is type(expected) and msg == expected
        assert type(msg.header.stamp) is type(expected.header.stamp)
    assert pairs[2 * 7][1].header.frame_id == "world" and pairs[2 * 8][1].header.frame_id == "odom"
    assert pairs[2 * 1500 + 1][1].name == ["a", "b"] and pairs[2 * 1501 + 1][1].name == ["a"]
    assert pairs[2 * 9][1].twist.covariance[35] == 35.0 * 9
    # a built message is a new object: changing one leaves the others (and their lists) alone
    pairs[0][1].twist.covariance[0] = 99.0
    assert pairs[2][1].twist.covariance[0] == 0.0 and next(bag.decoded("/odom"))[1].twist.covariance[0] == 0.0
    assert reader._DECODE_BLOCK < 5000  # the bag spans blocks
    for topic in bag.topics:  # and the fast path is the one taken
        first = next(bag.messages(topic))
        assert isinstance(
            reader._builder_for(bag.topics[topic], first, slow[topic](first.data)), MessageBuilder
        )


def test_an_undecodable_message_is_raised_where_it_lies(tmp_path):
    # decoding a block at a time does not lose the messages before a bad one
    with BagWriter(tmp_path / "x") as writer:
        for i in range(5):
            writer.write("/odom", ODOM, odom_cdr(i), 2 * i)
            writer.write("/fin_angle", JOINT, joint_cdr(i), 2 * i + 1)
        writer.write("/odom", ODOM, b"\x00\x01\x00\x00\x01", 20)
        writer.write("/fin_angle", JOINT, joint_cdr(9), 21)
    got = []
    with pytest.raises(
        BagError, match=r"at log time 0.000000020 s cannot be decoded as nav_msgs/msg/Odometry"
    ):
        for raw, msg in open_bag(tmp_path / "x").decoded():
            got.append(raw.log_time)
    assert got == list(range(10))
