"""ROS 2 (Jazzy, rclpy) for tcg-bt: run a learned TCG tree as a node, learn from rosbag2 recordings.

- `tcg_bt.ros.node`: the node class `TCGNode` and its rclpy wiring (needs rclpy), around
  `tcg_bt.ros.session` (sessions, outcomes, counts, health; no rclpy) and
  `tcg_bt.ros.observations` (perception messages onto the blackboard list; no rclpy);
- `tcg_bt.ros.lifecycle_node`: `TCGLifecycleNode`, the managed node (``--lifecycle``);
- `tcg_bt.ros.diagnostics`: the node's health as a ``/diagnostics`` message;
- `tcg_bt.ros.request_guards`: what rclpy would let a client do to the node, guarded;
- `tcg_bt.ros.parameters`: the parameters, their checks and the command line (no rclpy);
- `tcg_bt.ros.executor`: robot actions over a command and a done topic, the ROS clock;
- `tcg_bt.ros.action_executor`: robot actions as ROS 2 action goals (action servers), sent as
  `tcg_bt.ros.action_goals` (the goals file) says;
- `tcg_bt.ros.bags`: demonstrations from rosbag2 recordings (``tcg-bt learn --bag``);
- `tcg_bt.ros.levels`: the message forms of the action topics, shared by both;
- `tcg_bt.ros.streams`: perception messages to observations, per source (ids, one-shot
  results, detectors that stop publishing; no rclpy);
- the programs are in `tcg_bt.programs`: ``tcg-bt ros`` (`tcg_bt.programs.ros`, also
  ``python -m tcg_bt.programs.ros``), ``tcg-bt ros-ctl`` (`ros_ctl`), the topic tool
  (`topic`), the stress test (`ros_stress`) and the ROS benchmark (`ros_bench`).

docs/ros.md documents commands, parameters, topics and services.

Importing this package needs neither rclpy nor rosbags; the modules that use
them import them when called (`tcg_bt.ros.node` imports rclpy).
"""
