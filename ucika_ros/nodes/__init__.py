"""The ROS 2 nodes of ucika_ros, one class per module (ROS 2 demo style).

* ``fish_sim``     ``FishSim``: integrates the model, publishes state, /clock, diagnostics.
* ``motor_driver`` ``MotorDriver``: /motor_torque -> tail_actuation (eq. 22, phase continuous).
* ``recorder``     ``Recorder``: topics -> a rosbag2 MCAP bag (serialized subscriptions).
* ``player``       ``Player``: a bag -> its topics again, with /clock.
* ``graph``        runs the nodes in one process (``ucika run``).
* ``runner``       the ``main()`` they share (loopback DDS, init, spin, clean shutdown).

Each node module has ``main(args=None)`` for ``ros2 run ucika_ros <node>``. See docs/nodes.md.
"""
