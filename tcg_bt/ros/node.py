"""`tcg-bt ros` / `python -m tcg_bt.ros`: a learned TCG tree as an rclpy node.

The node builds the tree (`tcg_bt.ros.trees.build_tree`) and ticks it on a ROS
timer with the ROS clock, so ``use_sim_time`` with a ``/clock`` publisher works.
Between two periodic ticks it also ticks when the TCG's deadline (or the
running action's timeout) falls, with a one-shot timer, and when the driver
reports an action done, so neither a decision nor an action's end waits for
the next periodic tick.

Topics (relative to the node: ``~/x`` is ``/<namespace>/<node name>/x``):

- ``~/observation`` (sub, `std_msgs/String`, reliable, depth 1000): the human's
  actions, level-style or as explicit events (`tcg_bt.ros.levels`), stamped
  with the ROS time of arrival and appended to the blackboard list
  ``/tcg/observations``. Malformed messages and labels that are not
  transitions of the model are logged and ignored.
- ``~/action`` (pub, `std_msgs/String`): each action the TCG selects.
- ``~/decision`` (pub, `std_msgs/String`): each decision's explanation
  (`Decision.explain()`), including the session's end.
- ``~/tree`` (pub, `std_msgs/String`, transient local, depth 1): the ASCII tree
  and the TCG status line whenever a behaviour's status changes.
- ``command_topic`` / ``done_topic`` (parameters, default ``~/command`` /
  ``~/done``): the robot driver's two topics (`tcg_bt.ros.executor`).

Parameters: see `PARAMETERS` (``tcg-bt ros --help`` prints them).
"""
from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Sequence

from ..errors import InputError, TCGError

# name: (default, description). Every one can be set with `--ros-args -p name:=value`.
PARAMETERS: dict[str, tuple[object, str]] = {
    "model": ("", "the model file to load (tcg-bt learn -o MODEL); required"),
    "tree": ("tcg", "the tree: tcg (a TCGSelector over one robot-action leaf per model "
                    "action), object_naming, packaging, or a .py/.xml tree file"),
    "tick_hz": (10.0, "periodic tick rate in Hz of ROS time"),
    "tolerance": (-1.0, "ITR tolerance in s used when acting; negative: the model's own"),
    "fallback": ("auto", "action when nothing can be inferred: auto (the model's, ABORT if "
                         "it has one), an action label, or end (end the session as failed)"),
    "executor": ("topics", "how robot actions run: topics (command/done topics of a driver) "
                           "or sim (the model's mean duration times time_scale on the clock)"),
    "command_topic": ("~/command", "topic the action label is sent on to start it ('' stops it)"),
    "done_topic": ("~/done", "topic the driver reports LABEL (done) or !LABEL (failed) on"),
    "command_format": ("label", "what the command topic carries: label, or json (the whole "
                                "command: action, robot, phrase, gesture, motion, duration)"),
    "action_timeout": (0.0, "s after which an action with no done report counts as finished; "
                            "0: twice the model's mean duration plus 2 s"),
    "time_scale": (1.0, "sim executor: action durations are the model's means times this"),
    "wait_for_driver": (True, "topics executor: start the session only once a driver "
                              "subscribes to the command topic"),
    "sessions": (1, "sessions to run one after another; 0: for ever"),
    "exit_when_done": (False, "exit (status 0) after the last session instead of idling"),
}
MAX_LOGGED = 20          # malformed messages logged one by one; then once per second


def make_node(overrides: dict | None = None, node_name: str = "tcg"):
    """Build the node (an `rclpy.node.Node`); raises `InputError` for a bad parameter or model.

    The class is made here so that importing this module does not need rclpy.
    """
    import py_trees
    import rclpy.node
    from py_trees.common import Status
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from ..bt import OBSERVATIONS, status_line
    from ..model import load
    from ..observation import Observation
    from .executor import RosClock, SimExecutor, TopicExecutor
    from .levels import LevelTracker, Malformed, parse
    from .trees import build_tree, policy_of

    class TCGNode(rclpy.node.Node):
        def __init__(self) -> None:
            super().__init__(node_name, parameter_overrides=[
                Parameter(k, value=v) for k, v in (overrides or {}).items()])
            self.finished = False
            p = self._read_parameters()
            self.model = load(p["model"])
            self.clock = RosClock(self)
            self.period = 1.0 / p["tick_hz"]
            self.sessions, self.exit_when_done = p["sessions"], p["exit_when_done"]
            self.wait_for_driver = p["wait_for_driver"]
            fallback = None if p["fallback"] == "end" else p["fallback"]
            if fallback not in (None, "auto") and fallback not in self.model.nodes:
                raise InputError(f"fallback {fallback!r} is not an action of the model "
                                 f"(actions: {', '.join(self.model.actions)})", field="fallback")
            self.String = String
            self.pub_action = self.create_publisher(String, "~/action", 100)
            self.pub_decision = self.create_publisher(String, "~/decision", 100)
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                 reliability=ReliabilityPolicy.RELIABLE)
            self.pub_tree = self.create_publisher(String, "~/tree", latched)
            if p["executor"] == "topics":
                timeout = p["action_timeout"]
                self.robot = TopicExecutor(
                    self, p["command_topic"], p["done_topic"],
                    lambda c: timeout if timeout > 0 else 2 * c.duration + 2.0,
                    self.clock, on_done=self._tick, command_format=p["command_format"])
            else:
                self.robot = SimExecutor(p["time_scale"])
                self.wait_for_driver = False
            self.root, self.selector = build_tree(
                p["tree"], self.model, self.clock, self.robot, fallback=fallback,
                tolerance=None if p["tolerance"] < 0 else p["tolerance"])
            self.root.setup_with_descendants()
            self.bb = py_trees.blackboard.Client(name="ros_observations")
            self.bb.register_key(OBSERVATIONS, access=py_trees.common.Access.WRITE)
            self.tracker = LevelTracker()
            self.confidence: dict[str, float | None] = {}
            self.counts = {"messages": 0, "observations": 0, "malformed": 0, "unknown": 0}
            self.sub = self.create_subscription(String, "~/observation", self._on_observation,
                                                QoSProfile(depth=1000,
                                                           reliability=ReliabilityPolicy.RELIABLE))
            self.running = False
            self.done_sessions = 0
            self.published = 0
            self.session = None
            self.tree_key = None
            self.waiting: str | None = None
            self.next_tick = 0.0
            self.timer = self.create_timer(self.period, self._on_timer)
            self.oneshot = self.create_timer(self.period, self._on_oneshot, autostart=False)
            self.oneshot_at: float | None = None
            self._publish_tree()
            self.get_logger().info(
                f"tree {p['tree']!r} over {p['model']} ({len(self.model.nodes)} actions, "
                f"transitions {', '.join(self.model.transitions)}), {p['tick_hz']:g} Hz, "
                f"executor {p['executor']}" + (f" on {self.robot.publisher.topic_name} / "
                                               f"{self.robot.subscription.topic_name}"
                                               if p["executor"] == "topics" else ""))

        # --- parameters -----------------------------------------------------------------
        def _read_parameters(self) -> dict:
            p = {}
            for name, (default, doc) in PARAMETERS.items():
                desc = ParameterDescriptor(description=doc, read_only=True,
                                           dynamic_typing=isinstance(default, (int, float))
                                           and not isinstance(default, bool))
                p[name] = self.declare_parameter(name, default, desc).value
            for name, kind in (("tick_hz", float), ("tolerance", float), ("action_timeout", float),
                               ("time_scale", float), ("sessions", int)):
                v = p[name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v:
                    raise InputError(f"must be a number, got {v!r}", field=name)
                p[name] = kind(v)
            for name in ("wait_for_driver", "exit_when_done"):
                if not isinstance(p[name], bool):
                    raise InputError(f"must be true or false, got {p[name]!r}", field=name)
            for name in ("model", "tree", "fallback", "executor", "command_topic", "done_topic",
                         "command_format"):
                if not isinstance(p[name], str):
                    raise InputError(f"must be a string, got {p[name]!r}", field=name)
            if not p["model"]:
                raise InputError("no model given: --model MODEL or -p model:=MODEL", field="model")
            if not 0 < p["tick_hz"] <= 1000:
                raise InputError(f"must be in (0, 1000], got {p['tick_hz']}", field="tick_hz")
            if p["time_scale"] <= 0 or p["action_timeout"] < 0 or p["sessions"] < 0:
                raise InputError("time_scale must be > 0, action_timeout and sessions >= 0",
                                 field="time_scale/action_timeout/sessions")
            if p["command_format"] not in ("label", "json"):
                raise InputError(f"must be label or json, got {p['command_format']!r}",
                                 field="command_format")
            if p["executor"] not in ("topics", "sim"):
                raise InputError(f"must be topics or sim, got {p['executor']!r}", field="executor")
            return p

        # --- observations -----------------------------------------------------------------
        def _warn(self, kind: str, text: str) -> None:
            self.counts[kind] += 1
            if self.counts[kind] <= MAX_LOGGED:
                self.get_logger().warning(text)
            else:
                self.get_logger().warning(f"{text} ({self.counts[kind]} so far)",
                                          throttle_duration_sec=1.0)

        def _on_observation(self, msg) -> None:
            self.counts["messages"] += 1
            t = self.clock.now()
            try:
                event = parse(msg.data)
                changes = self.tracker.feed(event, t)
            except Malformed as exc:
                self._warn("malformed", f"ignored malformed observation: {exc}")
                return
            for ch in changes:
                label = ch[1]
                if label not in self.model.transitions:
                    if ch[0] == "onset":
                        self._warn("unknown", f"ignored observation {label}: not a transition of "
                                              f"the model ({', '.join(self.model.transitions)})")
                    continue
                if ch[0] == "onset":
                    self.confidence[label] = event.confidence
                    obs = Observation(label, ch[2], None, event.confidence)
                else:
                    conf = self.confidence.pop(label, None)
                    obs = Observation(label, ch[2], ch[3],
                                      conf if event.confidence is None else event.confidence)
                self._post(obs)

        def _post(self, obs) -> None:
            self.counts["observations"] += 1
            items = self.bb.get(OBSERVATIONS) if self.bb.exists(OBSERVATIONS) else None
            if not isinstance(items, list):
                items = []
                self.bb.set(OBSERVATIONS, items)
            items.append(obs)

        # --- ticking ----------------------------------------------------------------------
        def _on_timer(self) -> None:
            self.next_tick = self.clock.now() + self.period
            self._tick()

        def _on_oneshot(self) -> None:
            self.oneshot.cancel()
            self.oneshot_at = None
            self._tick()

        def _wait(self, why: str | None) -> bool:
            if why is not None and why != self.waiting:
                self.get_logger().info(why)
            self.waiting = why
            return why is not None

        def _tick(self) -> None:
            if self.finished or (self.sessions and self.done_sessions >= self.sessions):
                return
            now = self.clock.now()
            if not self.running:
                if self._wait("waiting for /clock (use_sim_time)" if now <= 0 else
                              f"waiting for a driver on {self.robot.publisher.topic_name}"
                              if self.wait_for_driver and not self.robot.driver_connected
                              else None):
                    return
                self.running = True
                self.published = 0
            self.root.tick_once()
            sel = self.selector
            if sel.session != self.session:
                self.session, self.published = sel.session, 0
            for d in policy_of(sel).decisions[self.published:]:
                self.get_logger().info(f"session {sel.session}: {d.explain()}")
                self.pub_decision.publish(self.String(data=d.explain()))
                if d.action is not None:
                    self.pub_action.publish(self.String(data=d.action))
            self.published = len(policy_of(sel).decisions)
            self._publish_tree()
            if sel.status in (Status.SUCCESS, Status.FAILURE):
                self.running = False
                self.done_sessions += 1
                self.get_logger().info(f"session {sel.session} ended: {sel.outcome} "
                                       f"({' '.join(r.label for r in sel.history)}); "
                                       f"{self.summary()}")
                if self.sessions and self.done_sessions >= self.sessions:
                    self.finished = self.exit_when_done
                    self.oneshot.cancel()
                    return
            self._schedule(now)

        def _schedule(self, now: float) -> None:
            """Tick again at the TCG deadline or action timeout if that comes before the next tick."""
            times = [t for t in (policy_of(self.selector).deadline, self.robot.pending)
                     if t is not None]
            at = min(times) if times else None
            if at is None or at >= self.next_tick:
                if self.oneshot_at is not None:
                    self.oneshot.cancel()
                    self.oneshot_at = None
                return
            if at == self.oneshot_at:
                return
            self.oneshot.cancel()
            self.oneshot.timer_period_ns = max(int((at - now) * 1e9), 100_000)
            self.oneshot.reset()
            self.oneshot_at = at

        def _publish_tree(self) -> None:
            key = tuple((b.id, b.status) for b in self.root.iterate())
            if key == self.tree_key:
                return
            self.tree_key = key
            text = py_trees.display.ascii_tree(self.root, show_status=True)
            self.pub_tree.publish(self.String(data=f"{text.rstrip()}\n{status_line(self.selector)}\n"))

        def summary(self) -> str:
            c = self.counts
            return (f"{c['messages']} observation messages: {c['observations']} observations "
                    f"posted, {c['malformed']} malformed and {c['unknown']} unknown ignored")

        def close(self) -> None:
            """Stop a running session (the driver is told to stop) and the timers."""
            self.timer.cancel()
            self.oneshot.cancel()
            if self.selector.status == Status.RUNNING:
                self.root.stop(Status.INVALID)
                self.get_logger().info(f"stopped session {self.selector.session} at shutdown")

    return TCGNode()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tcg-bt ros", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a learned TCG tree as a ROS 2 node.",
        epilog="parameters (--ros-args -p NAME:=VALUE):\n" + "\n".join(
            f"  {k:<16} {v[1]} (default {v[0]!r})" for k, v in PARAMETERS.items()))
    add_arguments(p)
    return p


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", help="model file (parameter model)")
    p.add_argument("--tree", help="tree name (parameter tree, default tcg)")
    p.add_argument("--tick-hz", type=float, help="tick rate (parameter tick_hz, default 10)")


def overrides_of(args) -> dict:
    """Command-line options as parameter values (they win over --ros-args -p)."""
    return {k: v for k, v in (("model", args.model), ("tree", args.tree),
                              ("tick_hz", args.tick_hz)) if v is not None}


def run(overrides: dict, ros_args: Sequence[str] = ()) -> int:
    """Spin the node until SIGINT/SIGTERM (or the last session with exit_when_done): exit status."""
    stop: list[int] = []

    def on_signal(signum, _frame) -> None:
        stop.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            import rclpy
        except ImportError as exc:
            print(f"tcg-bt ros: error: needs rclpy ({exc}): pip install 'tcg-bt[ros]'",
                  file=sys.stderr)
            return 2
        from rclpy.exceptions import ParameterException
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        rclpy.init(args=["tcg-bt-ros", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
        node = None
        try:
            try:
                node = make_node(overrides)
            except (TCGError, ValueError, ParameterException) as exc:
                print(f"tcg-bt ros: error: {exc}", file=sys.stderr)
                return 2
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stop and not node.finished and rclpy.ok():
                executor.spin_once(timeout_sec=0.05)
            if stop:
                node.get_logger().info(f"{signal.Signals(stop[0]).name}: shutting down; "
                                       f"{node.summary()}")
            node.close()
            # let the last messages (a stop command, the final decision) reach subscribers
            linger = time.monotonic() + (0.05 if stop else 0.3)
            while time.monotonic() < linger and rclpy.ok():
                executor.spin_once(timeout_sec=0.01)
            return 0
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        own, ros_args = argv[:i], argv[i:]
    else:
        own, ros_args = argv, []
    args = build_parser().parse_args(own)
    return run(overrides_of(args), ros_args)
