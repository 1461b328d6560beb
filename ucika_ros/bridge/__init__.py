"""ROS adapters shared by the nodes and the offline tools.

``messages``: model quantities to ROS messages; ``dds``: the loopback-only DDS environment
that everything calls before ``rclpy.init``. Importing this package never imports rclpy.
"""
