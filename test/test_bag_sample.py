"""The committed sample bag (bags/sample_paper_scenario) stays readable and complete."""

from __future__ import annotations

from pathlib import Path

import pytest

from ucika_ros.bag import open_bag

SAMPLE = Path(__file__).resolve().parents[1] / "bags" / "sample_paper_scenario"


def test_sample_bag_is_the_paper_scenario():
    bag = open_bag(SAMPLE)
    assert bag.notes == [] and not bag.recovered
    assert bag.size < 600 * 1024
    assert bag.duration_ns == 40_000_000_000 and bag.start_ns == 0
    for topic in ("/odom", "/pose", "/twist", "/joint_states", "/fin_angle", "/markers", "/clock", "/tf"):
        assert bag.topics[topic].message_count == 801  # 40 s at 20 Hz, both ends
    assert bag.topics["/robot_description"].message_count == bag.topics["/tf_static"].message_count == 1
    stored = bag.parameters
    assert stored["scenario.duration"] == 40.0
    assert stored["scenario.torque"] == pytest.approx((2.667 - 1.0) / 0.366)
    last = list(bag.decoded("/odom"))[-1][1]
    assert last.pose.pose.position.x > 1.0  # it swam forward


def test_sample_bag_reads_with_rosbags():
    pytest.importorskip("rosbags", reason="rosbags (the test extra) is the independent reader")
    from rosbags.highlevel import AnyReader

    with AnyReader([SAMPLE]) as reader:
        assert sum(1 for _ in reader.messages()) == open_bag(SAMPLE).message_count
