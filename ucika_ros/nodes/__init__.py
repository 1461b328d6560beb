"""The ROS 2 nodes of ucika_ros, one class per module (ROS 2 demo style).

* ``fish_sim``     ``FishSim``: integrates the model, publishes state, /clock, diagnostics.
* ``motor_driver`` ``MotorDriver``: /motor_torque -> tail_actuation (eq. 22, phase continuous).
* ``graph``        runs the nodes in one process (``ucika run``).

Each module has ``main(args=None)`` for ``ros2 run ucika_ros <node>``. See docs/nodes.md.
"""
