"""ucika_ros: a ROS 2 simulator of the UC-Ika 1 tuna-inspired fish robot."""

__version__ = "0.1.0"
