"""Taking the messages already waiting on a subscription, inside its callback.

rclpy's executors take one message per subscription per wait, and each wait rebuilds the
wait set of every node (~0.3-0.5 ms for the graph of ``ucika run``). A consumer in the
same executor as a fast publisher (the recorder and the monitor of nodes/graph.py, fed by
fish_sim running as fast as possible) would need one wait per message per topic; taking
what is already queued in the same callback needs one per burst (docs/performance.md).
"""

from __future__ import annotations

from rclpy.exceptions import InvalidHandle

__all__ = ["take_waiting"]


def take_waiting(subscription, limit: int) -> list:
    """Up to ``limit`` messages (``(message, info)`` pairs; raw bytes for a raw subscription)
    already received on ``subscription``, in order, without waiting."""
    taken = []
    try:
        with subscription.handle:
            for _ in range(limit):
                item = subscription.handle.take_message(subscription.msg_type, subscription.raw)
                if item is None:
                    break
                taken.append(item)
    except InvalidHandle:  # destroyed meanwhile: nothing more to take
        pass
    return taken
