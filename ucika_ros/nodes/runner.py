"""The ``main()`` every node shares: loopback DDS, init, spin, clean shutdown.

A bad parameter or an unusable bag is the user's to fix: one line on stderr and exit
status 2, no traceback. Ctrl-C (SIGINT) and SIGTERM end the spin; the node is destroyed
(the recorder closes its bag there) before the context shuts down.
"""

from __future__ import annotations

import sys
from typing import Callable

__all__ = ["run_node"]


def run_node(name: str, make_node: Callable[[], object], args=None,
             spin: Callable[[object], None] | None = None) -> int:
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.executors import ExternalShutdownException

    import rclpy

    from ucika_ros.bag.errors import BagError
    from ucika_ros.bridge.dds import ensure_loopback_dds
    from ucika_ros.model.parameters import ParameterError

    ensure_loopback_dds()
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = make_node()
        (spin or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, BagError, InvalidParameterValueException, InvalidParameterTypeException) as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
