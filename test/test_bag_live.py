"""The live graph recorded as fast as it runs: nothing lost, and a replay equals the record."""

from __future__ import annotations

import pytest

from ucika_ros.bag import open_bag

pytestmark = pytest.mark.ros

STAMPED = ("/odom", "/pose", "/twist", "/joint_states", "/fin_angle")


@pytest.fixture(scope="module")
def live_bag(tmp_path_factory):
    from ucika_ros.nodes.graph import run_graph

    path = tmp_path_factory.mktemp("live") / "run"
    result = run_graph(duration=4.0, bag=path, timeout=120)
    return path, result


def _stamps_ns(bag, topic):
    return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for _, m in bag.decoded(topic)]


def test_no_message_lost_at_full_speed(live_bag):
    """fish_sim publishes every 20 ms of sim time (50 Hz): the bag holds every tick, once."""
    path, result = live_bag
    bag = open_bag(path)
    period = 20_000_000
    for topic in STAMPED:
        stamps = _stamps_ns(bag, topic)
        assert stamps == sorted(set(stamps)), topic
        # From t = 0 to the last tick the recorder saw: no gap, no duplicate.
        assert stamps[0] == 0 and stamps == list(range(0, stamps[-1] + 1, period)), topic
        assert stamps[-1] >= 4_000_000_000 - period, topic
    clock = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for _, m in bag.decoded("/clock")]
    assert clock == sorted(clock) and clock[-1] >= stamps[-1]
    # The summary's counts agree with what is in the file.
    for topic, info in bag.topics.items():
        assert info.message_count == sum(1 for _ in bag.messages(topic)), topic


def test_record_then_replay_round_trip(live_bag, ros_context, ros_executor, spin_until, tmp_path):
    """The player republishes the bag; a second recorder's bag holds the same bytes."""
    from rclpy.parameter import Parameter

    from ucika_ros.nodes.player import Player
    from ucika_ros.nodes.recorder import make_recorder

    path, _ = live_bag
    topics = ["/odom", "/joint_states", "/fin_angle", "/motor_torque"]
    again = tmp_path / "replayed"
    recorder = make_recorder(
        context=ros_context, output=str(again), parameter_overrides=[Parameter("topics", value=topics)]
    )
    player = Player(
        context=ros_context,
        parameter_overrides=[
            Parameter("bag", value=str(path)),
            Parameter("rate", value=50.0),
            Parameter("start_paused", value=True),
            Parameter("topics", value=topics),
        ],
    )
    ros_executor.add_node(recorder)
    ros_executor.add_node(player)
    assert spin_until(
        ros_executor, lambda: all(p.get_subscription_count() > 0 for p in player.pubs.values()), timeout=20
    )
    player.paused = False
    assert spin_until(ros_executor, lambda: player.finished, timeout=60)
    spin_until(ros_executor, lambda: False, timeout=1.0)  # let the last messages arrive
    recorder.destroy_node()
    player.destroy_node()

    original, replayed = open_bag(path), open_bag(again)
    for topic in topics:
        want = [m.data for m in original.messages(topic)]
        got = [m.data for m in replayed.messages(topic)]
        assert want and got == want, topic


def _importable(type_name: str) -> bool:
    """Whether rclpy can publish the type (tf2_msgs is not on PyPI: the player skips /tf)."""
    import importlib.util

    return importlib.util.find_spec(type_name.split("/")[0]) is not None


def test_player_streams_the_bag(live_bag, ros_context, monkeypatch):
    """The player reads the bag as it plays: building it takes one message, not the bag
    (a 10 min bag: 0.12 s and +25 MB to start, against 1.95 s and +115 MB when loaded whole)."""
    from rclpy.parameter import Parameter

    from ucika_ros.bag.reader import Bag
    from ucika_ros.nodes.player import Player

    pulled = {"n": 0}
    original = Bag.messages

    def counting(self, topics=None):
        for message in original(self, topics):
            pulled["n"] += 1
            yield message

    monkeypatch.setattr(Bag, "messages", counting)
    path, _ = live_bag
    player = Player(context=ros_context, parameter_overrides=[Parameter("bag", value=str(path))])
    try:
        assert pulled["n"] == 1
        bag = open_bag(path)
        playable = sum(t.message_count for t in bag.topics.values() if _importable(t.type))
        assert player.total == playable > 1000
    finally:
        player.destroy_node()
