"""Kept for `tcg_bt.bench` and older imports: the ROS benchmark is `tcg_bt.programs.ros_bench`."""
from ..programs.ros_bench import *  # noqa: F401,F403
from ..programs.ros_bench import NodeProcess, ros_latency  # noqa: F401
