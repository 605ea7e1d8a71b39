"""`TCGNode`: a learned TCG tree as an rclpy node (`tcg-bt ros`, `tcg_bt.programs.ros`).

`TCGNode` (a plain `rclpy.node.Node`) and `tcg_bt.ros.lifecycle_node.TCGLifecycleNode`
(``--lifecycle``) share the wiring of `TCGNodeMixin`: import them, subclass them (override
`make_executor` or `make_tree` for your robot), or spin several in one process (each gets a
blackboard observation list of its own). What the wiring drives has no rclpy:
`tcg_bt.ros.session` (sessions, outcomes, counts, health) and `tcg_bt.ros.observations`
(perception messages to observations); `tcg_bt.ros.diagnostics` makes the health a message, and
`tcg_bt.ros.request_guards` answers what rclpy would let end the process.

The tree is a `py_trees.trees.BehaviourTree` ticked on a ROS timer with the ROS
clock, so ``use_sim_time`` with a ``/clock`` publisher works; its
`py_trees.visitors.SnapshotVisitor` says when a status changed, and only then is
the tree published. The tree's `setup` gets ``node=`` (the rclpy node, as in
py_trees_ros), so leaves of your own can make their publishers or clients there.
Between two periodic ticks the node also ticks when the TCG's
deadline (or the running action's timeout) falls, with a one-shot timer, and when
the driver or action server reports an action done, so neither a decision nor an
action's end waits for the next periodic tick.

Topics (relative to the node: ``~/x`` is ``/<namespace>/<node name>/x``):

- ``~/observation`` (sub, `std_msgs/String`, reliable, depth 1000): the human's
  actions, level-style, as explicit events or as complete responses
  (`tcg_bt.ros.levels`; ``observation_convention`` says what a bare label means),
  and ``observation2_topic`` when set (a second feed with a convention of its own);
  stamped with the ROS time of arrival and handed to `tcg_bt.ros.observations`, which
  appends them to the node's blackboard list (``/tcg/observations`` by default) and
  counts and ignores what cannot be used.
- ``~/action``, ``~/decision`` (pub): each action the TCG selects, each decision
  explained; ``~/tree`` (pub, transient local, depth 1): the ASCII tree and the
  TCG status line whenever a status changes.
- ``~/outcome`` (pub, reliable, transient local, depth 10): one JSON object per
  session end: ``{"session", "outcome", "reason", "actions"}``.
- ``/diagnostics`` (pub, `diagnostic_msgs/DiagnosticArray`, ``diagnostics_hz``, 1 Hz by
  default, of steady time, so it reports even while ``/clock`` is silent).
- ``~/start``, ``~/stop`` (services, `std_srvs/Trigger`): start a session (always, when
  the node is active and none runs: ``sessions`` bounds only what ``autostart`` runs), stop
  the running one (its action is stopped or its goal canceled).
- the robot: ``command_topic`` / ``done_topic`` (`tcg_bt.ros.executor`) or action
  servers (`tcg_bt.ros.action_executor`).

Session outcomes: ``success`` (the model ended the session after a terminal
action), ``failed`` (fallback ending, no inference, a failed action), ``stopped``
(``~/stop``, deactivation, shutdown), ``cut`` (the policy's length limit, or ROS
time jumping backwards: then a fresh session replaces the cut one and the cut one
does not count against ``sessions``).

Parameters: see `tcg_bt.ros.parameters.PARAMETERS` (``tcg-bt ros --help``).
"""
from __future__ import annotations

import json
from typing import Any

import py_trees
import rclpy
import rclpy.node
from py_trees.common import Status
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from ..bt import status_line
from ..bt.actions import SimExecutor
from ..errors import InputError
from ..model import load
from .diagnostics import diagnostic_array
from .executor import RosClock, TopicExecutor, Warnings
from .observations import ObservationInput, claim_key, release_key
from .parameters import PARAMETERS, check, resolve_model, unknown_parameters
from .request_guards import guard_clock, namesakes_warned, refuse_undeclared
from .session import SessionBook, outcome_of
from .trees import build_tree, policy_of

OUTCOME_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
TREE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
OBSERVATION_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
BACKWARDS = 1e-3          # s: ROS time going back by more than this is a jump


class TCGNodeMixin:
    """The node's rclpy wiring, shared by `TCGNode` and `TCGLifecycleNode` (mixed before the
    rclpy class): parameters, timers, topics and services around a `SessionBook` (``book``:
    sessions, outcomes, counts, health) and an `ObservationInput` (``observations``), neither
    of which needs rclpy. `configure` loads model, tree and executor; `activate` starts
    ticking; `deactivate` stops the session; `cleanup` releases the tree and the executor."""

    # parameters a subclass declares itself (after construction): not reported as unknown
    own_parameters: tuple[str, ...] = ()

    # --- construction (always) ---------------------------------------------------------------
    def _tcg_init(self) -> None:
        self.p = self._read_parameters()
        self.book = SessionBook(self.p)
        self.configured = self.active = False
        self.model = self.robot = self.tree = self.selector = None
        self.clock = RosClock(self)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)     # how long things are missing
        self.period = 1.0 / self.p["tick_hz"]
        self.warnings = Warnings(self.get_logger())
        self.observations = ObservationInput(
            self.book, self.warnings.warn,
            lambda text: self.get_logger().info(text, throttle_duration_sec=1.0),
            self.p["oneshot_duration"], self.p["level_timeout"])
        self.last_now: float | None = None
        self.timer = self.oneshot = None
        self.oneshot_at: float | None = None
        self.next_tick = 0.0
        self.published = 0
        self.selector_session = None
        self.name_taken = False             # another node has this name (`check_name_taken`)
        self.pub_action = self.create_publisher(String, "~/action", 100)
        self.pub_decision = self.create_publisher(String, "~/decision", 100)
        self.pub_tree = self.create_publisher(String, "~/tree", TREE_QOS)
        self.pub_outcome = self.create_publisher(String, "~/outcome", OUTCOME_QOS)
        from diagnostic_msgs.msg import DiagnosticArray
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        from std_srvs.srv import Trigger
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        conv = self.p["observation_convention"]
        self.sub = self.create_subscription(
            String, "~/observation",
            lambda msg: self._on_observation(msg, "observation", conv), OBSERVATION_QOS)
        self.sub2 = None
        if self.p["observation2_topic"]:
            conv2 = self.p["observation2_convention"]
            self.sub2 = self.create_subscription(
                String, self.p["observation2_topic"],
                lambda msg: self._on_observation(msg, "observation2", conv2), OBSERVATION_QOS)
        self.health_timer = self.create_timer(1.0 / self.p["diagnostics_hz"], self._on_health,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._jump = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1_000_000),
                          on_clock_change=False), post_callback=self._on_jump)
        self.add_on_set_parameters_callback(lambda ps: refuse_undeclared(self, ps, self.warnings))
        guard_clock(self, self.warnings)

    def _read_parameters(self) -> dict:
        p = {}
        for name, (default, doc) in PARAMETERS.items():
            desc = ParameterDescriptor(description=doc, read_only=True,
                                       dynamic_typing=isinstance(default, (int, float))
                                       and not isinstance(default, bool))
            p[name] = self.declare_parameter(name, default, desc).value
        # rclpy ignores an override the node does not declare: a misspelt name would run
        # with the default, so it is an error naming the closest parameter (exit 2)
        given = getattr(self, "_parameter_overrides", {}) or {}
        unknown = unknown_parameters([n for n in given if not self.has_parameter(n)],
                                     [*PARAMETERS, "use_sim_time", *self.own_parameters])
        if unknown:
            raise InputError("; ".join(unknown) + " (tcg-bt ros --help lists the parameters)")
        return check(p)

    @property
    def obs_key(self) -> str | None:
        """The blackboard key of this node's observation list (set by `configure`)."""
        return self.observations.key

    @property
    def use_sim_time(self) -> bool:
        return bool(self.get_parameter("use_sim_time").value)

    # --- what a subclass may override ---------------------------------------------------------
    def make_executor(self):
        """The robot's executor (`tcg_bt.bt.Executor`) from the parameters."""
        p = self.p
        timeout = p["action_timeout"]

        def timeout_for(command) -> float:
            return timeout if timeout > 0 else 2 * command.duration + 2.0
        if p["executor"] == "topics":
            return TopicExecutor(self, p["command_topic"], p["done_topic"], timeout_for,
                                 self.clock, on_done=self._tick,
                                 command_format=p["command_format"],
                                 timeout_means=p["action_timeout_means"],
                                 driver_grace=p["driver_grace"])
        if p["executor"] == "action":
            from .action_executor import ActionExecutor
            from .action_goals import load_goals
            goals = load_goals(p["action_goals"], self.model.actions)
            return ActionExecutor(self, goals, self.clock, server_timeout=p["server_timeout"],
                                  timeout_for=timeout_for, on_done=self._tick,
                                  cancel_timeout=p["cancel_timeout"])
        return SimExecutor(time_scale=p["time_scale"], log_size=100)

    def make_tree(self):
        """(root, selector) of the tree to tick (`tcg_bt.ros.trees.build_tree`)."""
        p = self.p
        fallback = None if p["fallback"] == "end" else p["fallback"]
        return build_tree(p["tree"], self.model, self.clock, self.robot, fallback=fallback,
                          tolerance=None if p["tolerance"] < 0 else p["tolerance"],
                          perception=p["perception_model"])

    def on_session_end(self, outcome: dict) -> None:
        """Called after each session's outcome is published (a hook for subclasses)."""

    # --- life cycle ---------------------------------------------------------------------------
    def configure(self) -> None:
        """Load the model, the executor and the tree; raises `InputError` for bad input."""
        p = self.p
        self.model = load(resolve_model(p["model"]))
        fallback = None if p["fallback"] == "end" else p["fallback"]
        if fallback not in (None, "auto") and fallback not in self.model.nodes:
            raise InputError(f"fallback {fallback!r} is not an action of the model "
                             f"(actions: {', '.join(self.model.actions)})", field="fallback")
        self.robot = self.make_executor()
        me, key = self.get_fully_qualified_name(), None
        try:
            root, self.selector = self.make_tree()
            key = claim_key(p["observations_key"], me)
            if self.selector.observations_key != key:
                self.selector.use_observations_key(key)
            self.tree = py_trees.trees.BehaviourTree(root)
            self.snapshot = py_trees.visitors.SnapshotVisitor()
            self.tree.add_visitor(self.snapshot)
            self.tree.setup(node=self)
        except BaseException:
            destroy = getattr(self.robot, "destroy", None)
            if destroy is not None:
                destroy()
            self.robot = None
            release_key(key, me)
            raise
        bb = py_trees.blackboard.Client(name=f"ros_observations {me}")
        bb.register_key(key, access=py_trees.common.Access.WRITE)
        self.observations.attach(self.model, key, bb)
        self.tree_text = None
        self.configured = True
        self._publish_tree(force=True)
        ex = p["executor"]
        where = (f" on {self.robot.publisher.topic_name} / {self.robot.subscription.topic_name}"
                 if ex == "topics" else f" ({p['action_goals']})" if ex == "action" else "")
        self.get_logger().info(
            f"tree {p['tree']!r} over {resolve_model(p['model'])} "
            f"({len(self.model.nodes)} actions, "
            f"transitions {', '.join(self.model.transitions)}), {p['tick_hz']:g} Hz, "
            f"executor {ex}{where}, observations on blackboard {self.obs_key}")

    def activate(self) -> None:
        """Start ticking (sessions start as `autostart` and ``~/start`` say)."""
        if self.timer is None:
            self.timer = self.create_timer(self.period, self._on_timer)
            self.oneshot = self.create_timer(self.period, self._on_oneshot, autostart=False)
        else:
            self.timer.reset()
        self.active = True

    def deactivate(self, reason: str = "deactivated") -> None:
        """Stop the running session (its action is stopped) and the ticking."""
        self.stop_session("stopped", reason)
        self.active = False
        if self.timer is not None:
            self.timer.cancel()
            self.oneshot.cancel()
            self.oneshot_at = None

    def cleanup(self) -> None:
        """Release the tree, the executor's topics or action clients and the timers."""
        if self.active:
            self.deactivate()
        for t in (self.timer, self.oneshot):
            if t is not None:
                self.destroy_timer(t)
        self.timer = self.oneshot = None
        if self.tree is not None:
            self.tree.shutdown()
        destroy = getattr(self.robot, "destroy", None)
        if destroy is not None:
            destroy()
        release_key(self.obs_key, self.get_fully_qualified_name())
        self.observations.detach()
        self.model = self.robot = self.tree = self.selector = None
        self.configured = False

    def close(self, reason: str = "shutdown") -> None:
        """Stop a running session (the robot is told to stop) and the timers."""
        if self.active:
            self.deactivate(reason)

    # --- services -----------------------------------------------------------------------------
    def _on_start(self, _request, response):
        """``~/start``: a session starts when the node is active and none runs (always: also
        once the ``sessions`` are done; see `tcg_bt.ros.session`)."""
        response.success, response.message = self.book.request_start(self.active)
        if response.success:
            self._tick()
        return response

    def _on_stop(self, _request, response):
        self.book.request_stop()
        if self.stop_session("stopped", "stop requested (~/stop)"):
            response.success, response.message = True, f"session {self.book.number} stopped"
        else:
            response.success, response.message = True, "no session was running"
        return response

    # --- observations -------------------------------------------------------------------------
    def _on_observation(self, msg, source: str = "observation", convention: str = "level") -> None:
        """One perception message, stamped with the ROS time of its arrival (never raises)."""
        self.observations.receive(getattr(msg, "data", None), self.clock.now(), source,
                                  convention)

    # --- ticking ------------------------------------------------------------------------------
    def _on_timer(self) -> None:
        self.next_tick = self.clock.now() + self.period
        self._tick()

    def _on_oneshot(self) -> None:
        self.oneshot.cancel()
        self.oneshot_at = None
        self._tick()

    def _on_jump(self, _jump) -> None:
        if self.active:
            self._tick()

    def _wait(self, why: str | None) -> bool:
        if why is not None and why != self.book.waiting:
            self.get_logger().info(why)
        return self.book.wait(why)

    def _may_start(self, now: float) -> bool:
        if not self.book.want_start:
            return False
        robot = self.robot
        return not self._wait(
            "waiting for /clock (use_sim_time)" if now <= 0 else
            f"waiting for a driver on {robot.publisher.topic_name}"
            if self.p["wait_for_driver"] and isinstance(robot, TopicExecutor)
            and not robot.driver_connected else None)

    def _tick(self) -> None:
        if not self.active or self.book.finished or self.tree is None:
            return
        now = self.clock.now()
        if self.last_now is not None and now < self.last_now - BACKWARDS:
            self._time_went_back(self.last_now, now)
        self.last_now = now
        if not self.book.running:
            if not self._may_start(now):
                return
            self._begin_session(now)
        self.observations.expire(now)
        self.tree.tick()
        self._publish_decisions()
        self._publish_tree()
        if self.selector.status in (Status.SUCCESS, Status.FAILURE):
            self._end_session(*outcome_of(self.selector, getattr(self.robot, "reason", None)))
            return
        self._schedule(now)

    def _begin_session(self, now: float) -> None:
        number = self.book.begin(now)
        self.published = 0
        self.observations.begin(now)
        self.get_logger().info(f"session {number} starting")

    def _publish_decisions(self) -> None:
        sel = self.selector
        if sel.session != self.selector_session:
            self.selector_session, self.published = sel.session, 0
        decisions = policy_of(sel).decisions
        for d in decisions[self.published:]:
            text = d.explain()
            heard = self.observations.heard_as(d.context.get("T"))
            if heard is not None:      # the trigger was a complete response: how it was timed
                text += f" [{heard}]"
            self.get_logger().info(f"session {self.book.number}: {text}")
            self.pub_decision.publish(String(data=text))
            if d.action is not None:
                self.pub_action.publish(String(data=d.action))
            self.book.last_decision_at = self.clock.now()
        self.published = len(decisions)

    def _end_session(self, outcome: str, reason: str, count: bool = True) -> None:
        record = self.book.end(outcome, reason, [r.label for r in self.selector.history], count)
        self.pub_outcome.publish(String(data=json.dumps(record)))
        self.get_logger().info(f"session {record['session']} ended: {outcome} "
                               f"({' '.join(record['actions'])}); {reason}; {self.summary()}")
        if self.oneshot is not None:
            self.oneshot.cancel()
            self.oneshot_at = None
        self.on_session_end(record)

    def stop_session(self, outcome: str, reason: str, count: bool = True) -> bool:
        """End the running session now (its action is stopped); False when none runs."""
        if not self.book.running:
            return False
        self.tree.root.stop(Status.INVALID)
        self._publish_decisions()
        self._publish_tree(force=True)
        self._end_session(outcome, reason, count)
        return True

    def _time_went_back(self, before: float, now: float) -> None:
        why = f"ROS time jumped back from {before:.3f} to {now:.3f} s"
        self.get_logger().warning(f"{why}: stopping the running action and starting a fresh "
                                  "session" if self.book.running else why)
        self.next_tick = now + self.period
        if self.timer is not None:
            self.timer.reset()
        self.stop_session("cut", why, count=False)

    def _schedule(self, now: float) -> None:
        """Tick again at the TCG deadline or action timeout if that comes before the next tick."""
        times = [t for t in (policy_of(self.selector).deadline, getattr(self.robot, "pending", None),
                             self.observations.next_expiry())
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

    def _publish_tree(self, force: bool = False) -> None:
        snap = self.snapshot
        if not (force or snap.changed or snap.visited.keys() != snap.previously_visited.keys()):
            return
        text = py_trees.display.ascii_tree(self.tree.root, show_status=True)
        text = f"{text.rstrip()}\n{status_line(self.selector)}\n"
        if text != self.tree_text:
            self.tree_text = text
            self.pub_tree.publish(String(data=text))

    # --- health -------------------------------------------------------------------------------
    def _on_health(self) -> None:
        self.check_name_taken()
        now = self.clock.now()
        if self.active and self.last_now is not None and now < self.last_now - BACKWARDS:
            self._tick()          # timers on ROS time may wait for the new time to catch up
        if self.active and self.use_sim_time and now <= 0 and self.book.want_start:
            self.get_logger().info("waiting for /clock (use_sim_time): no time received yet",
                                   throttle_duration_sec=10.0)
        self._publish_diagnostics(now)

    def check_name_taken(self) -> bool:
        """Whether another node on the graph has this node's name and namespace (two such
        nodes would both command one driver and answer one ~/start): warned about once on the
        log, as soon as discovery shows it (checked with each diagnostics report)."""
        if not self.name_taken:
            self.name_taken = namesakes_warned(self)
        return self.name_taken

    def state(self) -> str:
        """unconfigured, inactive, running, waiting, finished or idle (`SessionBook.state`)."""
        return self.book.state(self.configured, self.active)

    def summary(self) -> str:
        return self.book.summary()

    def health(self, now: float) -> tuple[list[str], list[str], dict[str, str]]:
        """(errors, warnings, key/values) for /diagnostics (`SessionBook.health`)."""
        robot, driver = self.robot, None
        if isinstance(robot, TopicExecutor):      # a driver is needed while a session runs
            needed = self.book.running or self.p["wait_for_driver"]
            driver = (robot.publisher.topic_name, robot.driver_connected or not needed)
        return self.book.health(
            now, self.steady.now().nanoseconds / 1e9, self.state(),
            use_sim_time=self.use_sim_time, robot=robot, driver=driver,
            discarded=self.selector.counts.get("discarded", 0) if self.selector is not None
            else None)

    def _publish_diagnostics(self, now: float) -> None:
        errors, warnings, values = self.health(now)
        self.pub_diagnostics.publish(diagnostic_array(
            self.get_fully_qualified_name(), errors, warnings, values, self.book.number,
            self.get_clock().now().to_msg()))


class TCGNode(TCGNodeMixin, rclpy.node.Node):
    """The node: configured and active once built; raises `InputError` for a bad parameter,
    model, tree or goals file. `overrides` are parameter values (they win over
    ``--ros-args -p``); other keyword arguments go to `rclpy.node.Node`."""

    def __init__(self, node_name: str = "tcg", overrides: dict | None = None, **kwargs: Any):
        super().__init__(node_name, parameter_overrides=[
            Parameter(k, value=v) for k, v in (overrides or {}).items()], **kwargs)
        try:
            self._tcg_init()
            self.configure()
        except BaseException:
            self.destroy_node()
            raise
        self.activate()


__all__ = ["PARAMETERS", "TCGNode", "TCGNodeMixin"]
