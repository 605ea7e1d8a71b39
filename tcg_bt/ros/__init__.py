"""ROS 2 (Jazzy, rclpy) for tcg-bt: run a learned TCG tree as a node, learn from rosbag2 recordings.

- `tcg_bt.ros.node`: the node (``tcg-bt ros`` or ``python -m tcg_bt.ros``);
- `tcg_bt.ros.executor`: robot actions over a command and a done topic, the ROS clock;
- `tcg_bt.ros.bags`: demonstrations from rosbag2 recordings (``tcg-bt learn --bag``);
- `tcg_bt.ros.levels`: the message forms of the action topics, shared by both;
- `tcg_bt.ros.topic`: `ros2 topic echo/pub` for String topics with rclpy only.

README.md here is the README's robot section (commands, parameters, topics).

Importing this package needs neither rclpy nor rosbags; the modules that use
them import them when called.
"""
