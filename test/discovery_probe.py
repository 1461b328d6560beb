"""One process of the discovery test (test_dds.py): a node that publishes its name on
/discovery_probe and prints "ALL <seconds>" once it has heard every other name given on its
command line; it keeps publishing until its stdin closes, so the others hear it too.

    python test/discovery_probe.py NAME OTHER1 OTHER2 ...
"""

import sys
import threading
import time

from ucika_ros.bridge.dds import configure_dds


def main() -> int:
    name, others = sys.argv[1], set(sys.argv[2:])
    configure_dds()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(name)
    heard: set[str] = set()
    node.create_subscription(String, "/discovery_probe", lambda m: heard.add(m.data), 100)
    pub = node.create_publisher(String, "/discovery_probe", 100)
    node.create_timer(0.1, lambda: pub.publish(String(data=name)))
    done = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    start, reported = time.monotonic(), False
    while not done.is_set():
        executor.spin_once(timeout_sec=0.05)
        if not reported and others <= heard:
            print(f"ALL {time.monotonic() - start:.3f}", flush=True)
            reported = True
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    print("HEARD " + " ".join(sorted(heard - {name})), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
