"""Robot actions as ROS 2 action goals (`executor:=action`, `tcg_bt.ros.action_executor`) against
a real Fibonacci action server (test_msgs) in another process: through the node (success, abort,
no server, stop and shutdown cancel the goal), and from a Python tree in this process
(preemption cancels). The goals file is tested in `test_action_goals`."""
import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("test_msgs")

import yaml  # noqa: E402

from tests.ros_harness import ROOT, harness, models, ros, run_session  # noqa: E402,F401

NEVER_CORRECT = ["COMMAND", "PROMPT", "PROMPT", "PROMPT", "PROMPT", "ABORT"]
FIB = "test_msgs/action/Fibonacci"


class Server:
    """tests/ros_fibonacci_server.py in a subprocess; `log()` is what it printed."""

    def __init__(self, tmp_path, name=None, wait=True):
        self.name = name or f"/fib_{uuid.uuid4().hex[:8]}"
        self.path = tmp_path / f"server{self.name[1:]}_{uuid.uuid4().hex[:4]}.log"
        self.file = open(self.path, "w+")
        self.proc = subprocess.Popen([sys.executable, str(ROOT / "tests" / "ros_fibonacci_server.py"),
                                      self.name], stdout=self.file, stderr=subprocess.STDOUT,
                                     env={**os.environ, "PYTHONUNBUFFERED": "1"})
        end = time.monotonic() + 60
        while wait and "ready" not in self.log():
            assert self.proc.poll() is None and time.monotonic() < end, self.log()
            time.sleep(0.05)

    def log(self):
        self.file.flush()
        return self.path.read_text()

    def close(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.file.close()


@pytest.fixture
def server(ros, tmp_path):
    s = Server(tmp_path)
    yield s
    s.close()


def goals_file(tmp_path, goals):
    path = tmp_path / "goals.yaml"
    path.write_text(yaml.safe_dump(goals))
    return path


def first_outcome(h, timeout=90):
    """The node's session (exit_when_done, no driver) run to the node's exit 0: its outcome."""
    h.start(driver=False)
    assert h.wait_exit(timeout) == 0, h.output()
    h.spin(lambda: h.outcomes, 10)
    return h.outcomes[0]


def action_params(path, **more):
    return {"executor": "action", "action_goals": str(path), "action_timeout": 600.0,
            "server_timeout": 600.0, **more}


def test_goals_through_the_node(harness, server, tmp_path):
    """Each action sends one goal (COMMAND its own, the rest the default); each successful
    result ends its action; feedback is logged; the outcome is success."""
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB, "goal": {"order": 2}},
                                 "COMMAND": {"goal": {"order": 3}}})
    h = harness("object_naming", speed=20.0, params=action_params(path, exit_when_done=True))
    o = first_outcome(h)
    assert h.sequence == NEVER_CORRECT
    log = server.log()
    assert log.count("goal order=3") == 1 and log.count("goal order=2") == 5, log
    assert log.count("succeeded") == 6, log
    assert "COMMAND feedback from" in h.output()
    assert o["outcome"] == "success" and o["actions"] == NEVER_CORRECT


def test_aborted_goal_fails_the_session(harness, server, tmp_path):
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB, "goal": {"order": 1}},
                                 "PROMPT": {"goal": {"order": 100}}})
    h = harness("object_naming", speed=20.0, params=action_params(path, exit_when_done=True))
    o = first_outcome(h)
    assert h.sequence == ["COMMAND", "PROMPT"]
    assert o["outcome"] == "failed" and "aborted" in o["reason"] and server.name in o["reason"], o


def test_rejected_goal_fails_the_session(harness, server, tmp_path):
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB, "goal": {"order": 99}}})
    h = harness("object_naming", speed=20.0, params=action_params(path, exit_when_done=True))
    o = first_outcome(h)
    assert o["outcome"] == "failed" and "rejected" in o["reason"]


def test_no_server_fails_the_action_naming_it(harness, tmp_path):
    path = goals_file(tmp_path, {"default": {"server": "/nobody_serves_this", "type": FIB,
                                             "goal": {"order": 1}}})
    h = harness("object_naming", speed=20.0,
                params=action_params(path, exit_when_done=True, server_timeout=2.0))
    o = first_outcome(h)
    assert h.sequence == ["COMMAND"]
    assert o["outcome"] == "failed", o
    assert "action server /nobody_serves_this not available within 2 s" in o["reason"], o


def test_stop_and_shutdown_cancel_the_goal(harness, server, tmp_path):
    from std_srvs.srv import Trigger
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 1000}}})
    h = harness("object_naming", speed=SPEED_SLOW, params=action_params(path, sessions=0))
    h.start(driver=False)
    h.spin(lambda: "goal order=1000" in server.log(), 60)
    assert h.call(Trigger, "stop").success
    h.spin(lambda: "canceled order=1000" in server.log(), 60)
    h.spin(lambda: h.outcomes, 10)
    assert h.outcomes[0]["outcome"] == "stopped"
    assert h.call(Trigger, "start").success
    h.spin(lambda: server.log().count("goal order=1000") == 2, 60)
    h.proc.send_signal(signal.SIGTERM)
    assert h.wait_exit(30) == 0, h.output()
    h.spin(lambda: server.log().count("canceled order=1000") == 2, 30)
    assert "Traceback" not in h.output()


SPEED_SLOW = 2.0


def test_no_goal_overlap_over_50_stop_start_cycles(harness, server, tmp_path):
    """~/stop then ~/start at once, 50 times, against a server that ends every other canceled
    goal 0.2 s after its cancel and refuses the cancel of the others (they succeed 0.2 s
    later): each next goal is sent only once the previous one has ended (the server never
    runs two at once), and none is lost."""
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 5002}}})
    h = harness("object_naming", speed=SPEED_SLOW,
                params=action_params(path, sessions=0, cancel_timeout=60.0))
    h.start(driver=False)
    start, stop = h.triggers()
    cycles = 50
    for i in range(1, cycles + 1):
        h.spin(lambda: server.log().count("goal order=5002") == i, 60)
        assert stop().success
        assert start().success
    h.spin(lambda: server.log().count("goal order=5002") == cycles + 1, 60)
    log = server.log()
    assert "overlap" not in log, log
    events = [line.split(" order")[0] for line in log.splitlines() if "order=5002" in line]
    assert events == ["goal", "canceled", "goal", "cancel refused", "succeeded"] \
        * (cycles // 2) + ["goal"], log
    out = h.output()
    assert out.count(f"action server {server.name} refused to cancel the goal of COMMAND") \
        == cycles // 2, out
    assert "COMMAND waits for the goal of COMMAND on " + server.name in out
    assert "Traceback" not in out
    h.spin(lambda: len(h.outcomes) >= cycles, 30)
    assert {o["outcome"] for o in h.outcomes} == {"stopped"}, h.outcomes


def test_refused_cancel_is_an_error_and_blocks_the_server(harness, server, tmp_path):
    """A server that refuses the cancel: logged as an error; the next session's goal waits
    cancel_timeout, then fails naming the server (nothing is sent to it); /diagnostics
    says ERROR."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from std_srvs.srv import Trigger
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 3600}}})      # 60 s, uncancelable
    h = harness("object_naming", speed=SPEED_SLOW,
                params=action_params(path, sessions=0, cancel_timeout=2.0))
    got = []
    h.node.create_subscription(DiagnosticArray, f"{h.ns}/diagnostics",
                               lambda m: got.extend(m.status), 10)
    h.start(driver=False)
    h.spin(lambda: "goal order=3600" in server.log(), 60)
    assert h.call(Trigger, "stop").success
    h.spin(lambda: "cancel refused order=3600" in server.log(), 30)
    assert h.call(Trigger, "start").success
    h.spin(lambda: len(h.outcomes) >= 2, 60)
    o = h.outcomes[1]
    assert o["outcome"] == "failed" and server.name in o["reason"], o
    assert "refused the cancel" in o["reason"] and "cancel_timeout 2 s" in o["reason"], o
    h.spin(lambda: got and got[-1].level == DiagnosticStatus.ERROR, 30)
    assert f"action server {server.name} refused to cancel the goal of COMMAND" \
        in got[-1].message, got[-1].message
    out = h.output()
    assert f"action server {server.name} refused to cancel the goal of COMMAND" in out, out
    assert server.log().count("goal order=3600") == 1 and "overlap" not in server.log()


@pytest.mark.parametrize("death", ["after_stop", "killed_mid_goal"])
def test_a_respawned_server_gets_the_first_goal(harness, server, tmp_path, death):
    """The action server ends and a new one of the same name starts, three times: after_stop
    (the goal canceled by ~/stop, then SIGINT; ~/start at once asks for the next session) or
    killed_mid_goal (SIGKILL while its goal runs: the node sees the new instance and fails
    the lost goal at once, saying so, rather than waiting for a result that never comes).
    Each time the next session's first goal reaches the new server (none is lost to
    discovery, nor kept waiting for the dead server's goal)."""
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 1000}}})
    h = harness("object_naming", speed=SPEED_SLOW,
                params=action_params(path, sessions=0, autostart=False, server_timeout=20.0))
    h.start(driver=False)
    start, stop = h.triggers()
    current = server
    for i in range(4):          # the first server, then three respawned ones
        n = len(h.outcomes)
        assert start().success          # the goal waits for the new server, if need be
        h.spin(lambda: "goal order=1000" in current.log() or len(h.outcomes) > n, 60)
        assert "goal order=1000" in current.log(), (i, h.outcomes, h.output())
        if death == "killed_mid_goal" and i < 3:
            current.proc.kill()
            current.proc.wait()
            current.close()
            current = Server(tmp_path, name=server.name, wait=False)     # respawned
            h.spin(lambda: len(h.outcomes) > n, 60)
            o = h.outcomes[-1]
            assert o["outcome"] == "failed" and f"action server {server.name} restarted " \
                "while the goal of COMMAND ran: the goal is lost" in o["reason"], o
            continue
        assert stop().success
        h.spin(lambda: "canceled order=1000" in current.log(), 30)
        current.close()
        if i < 3:
            current = Server(tmp_path, name=server.name, wait=False)     # respawned
    h.spin(lambda: len(h.outcomes) == 4, 30)
    want = ["failed"] * 3 if death == "killed_mid_goal" else ["stopped"] * 3
    assert [o["outcome"] for o in h.outcomes] == want + ["stopped"], h.outcomes
    assert "Traceback" not in h.output()


def test_unanswered_goal_fails_at_server_timeout(harness, server, tmp_path):
    """A server that does not answer the goal request: the action fails at server_timeout,
    not at action_timeout."""
    # the server answers after 40 s; server_timeout leaves discovery 15 s on a loaded machine
    # (it took more than 5 s once in three runs here)
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 4400}}})
    h = harness("object_naming", speed=SPEED_SLOW,
                params=action_params(path, exit_when_done=True, server_timeout=15.0))
    o = first_outcome(h)
    assert o["outcome"] == "failed", o
    assert f"action server {server.name} did not answer the goal of COMMAND within " \
        "server_timeout 15 s" in o["reason"], o


def test_action_timeout_cancels_the_goal(harness, server, tmp_path):
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 1000}}})
    h = harness("object_naming", speed=SPEED_SLOW,
                params=action_params(path, exit_when_done=True, action_timeout=4.0))
    o = first_outcome(h)
    h.spin(lambda: "canceled order=1000" in server.log(), 30)
    assert o["outcome"] == "failed" and "goal canceled" in o["reason"], o
    assert h.sequence == ["COMMAND"]


@pytest.mark.realtime
def test_python_tree_preemption_cancels(ros, server):
    """The executor from a Python tree in this process: a leaf's goal succeeds; a preempted
    leaf (stopped by its parent) cancels its goal on the server, and the next leaf's goal for
    that server is sent only once the canceled one has ended."""
    import py_trees
    from py_trees.common import Status

    from tcg_bt.bt import NaoAction
    from tcg_bt.ros.action_executor import ActionExecutor
    from tcg_bt.ros.action_goals import load_goals
    from tcg_bt.ros.executor import RosClock
    node = rclpy.create_node(f"tree_{uuid.uuid4().hex[:6]}")
    ex = rclpy.executors.SingleThreadedExecutor()
    ex.add_node(node)
    try:
        goals = load_goals({"default": {"server": server.name, "type": FIB, "goal": {"order": 3}},
                            "PROMPT": {"goal": {"order": 2005}}}, ["COMMAND", "PROMPT"])
        robot = ActionExecutor(node, goals, server_timeout=60.0, timeout_for=120.0)
        clock = RosClock(node)

        def run(leaf, until, timeout=60.0):
            end = time.monotonic() + timeout
            while not until():
                assert time.monotonic() < end, server.log()
                leaf.tick_once()
                ex.spin_once(timeout_sec=0.02)

        command = NaoAction("COMMAND", clock=clock, executor=robot)
        run(command, lambda: command.status == Status.SUCCESS)
        assert robot.last_feedback is not None and list(robot.last_feedback.sequence)[:3] == [0, 1, 1]
        prompt = NaoAction("PROMPT", clock=clock, executor=robot)
        run(prompt, lambda: "goal order=2005" in server.log() and robot._handle is not None)
        assert prompt.status == Status.RUNNING
        prompt.stop(Status.INVALID)                     # preempted (its cancel takes 0.5 s)
        again = NaoAction("COMMAND", clock=clock, executor=robot)    # the same server at once
        run(again, lambda: again.status == Status.SUCCESS)
        assert "canceled order=2005" in server.log()
        events = [line for line in server.log().splitlines() if "order=" in line]
        assert events.index("canceled order=2005") < events.index("goal order=3", 1), events
        assert "overlap" not in server.log(), server.log()
        assert robot.counts["cancelled"] == 1 and robot.counts["succeeded"] == 2
        assert robot.counts["cancel_waits"] == 1
        del py_trees
    finally:
        ex.shutdown()
        node.destroy_node()


def test_diagnostics_warn_when_a_server_is_gone(harness, server, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 1000}}})
    h = harness("object_naming", speed=SPEED_SLOW, params=action_params(path, server_timeout=3.0))
    got = []
    h.node.create_subscription(DiagnosticArray, f"{h.ns}/diagnostics",
                               lambda m: got.extend(m.status), 10)
    h.start(driver=False)

    def values():
        return {kv.key: kv.value for kv in got[-1].values} if got else {}
    h.spin(lambda: values().get(f"server {server.name}") == "available", 60)
    assert got[-1].level == DiagnosticStatus.OK, got[-1]
    server.close()
    h.spin(lambda: got and got[-1].level == DiagnosticStatus.WARN
           and f"action server {server.name} is gone" in got[-1].message, 60)
    assert values()[f"server {server.name}"] == "not available"
    # gone for longer than server_timeout (3 s of steady time): the node cannot act, ERROR
    h.spin(lambda: got[-1].level == DiagnosticStatus.ERROR, 60)
    assert f"action server {server.name} is gone for" in got[-1].message, got[-1].message
    assert "server_timeout 3 s" in got[-1].message, got[-1].message


def test_another_publisher_on_the_status_topic_never_puts_two_goals_on_the_server(harness, server,
                                                                                  tmp_path):
    """issue 23: a node publishing on the server's status topic (a bridge, a second server of
    the same name, an attacker) looked like a restarted server: the running goal was dropped
    without a cancel, and the next session's goal ran beside it (``overlap active=2``). Now the
    running action fails, its goal is canceled, and the next goal waits until it has ended."""
    from action_msgs.msg import GoalStatusArray
    path = goals_file(tmp_path, {"default": {"server": server.name, "type": FIB,
                                             "goal": {"order": 2005}}})      # slow cancel
    h = harness("object_naming", speed=SPEED_SLOW,
                params=action_params(path, sessions=0, autostart=False, cancel_timeout=60.0))
    h.start(driver=False)
    start, _stop = h.triggers()
    assert start().success
    h.spin(lambda: "goal order=2005" in server.log(), 60)
    fake = h.node.create_publisher(GoalStatusArray, f"{server.name}/_action/status", 10)
    h.spin(lambda: h.outcomes, 60)
    assert h.outcomes[0]["outcome"] == "failed" and "restarted while the goal of COMMAND ran" \
        in h.outcomes[0]["reason"], h.outcomes
    assert start().success
    h.spin(lambda: server.log().count("goal order=2005") == 2, 60)
    log = server.log()
    assert "overlap" not in log, log
    events = [line.split(" order")[0] for line in log.splitlines() if "order=2005" in line]
    assert events == ["goal", "canceled", "goal"], log
    assert "Traceback" not in h.output() and "a callback raised" not in h.output()
    h.node.destroy_publisher(fake)


def test_an_action_started_or_polled_after_destroy_fails_without_raising(ros):
    """A Python tree ticking an executor its program already destroyed: the action fails with
    a reason (a KeyError was raised inside the tick)."""
    from py_trees.common import Status

    from tcg_bt.bt.actions import Command
    from tcg_bt.ros.action_executor import ActionExecutor
    from tcg_bt.ros.action_goals import load_goals
    node = rclpy.create_node(f"gone_{uuid.uuid4().hex[:6]}")
    try:
        goals = load_goals({"default": {"server": "/nobody", "type": FIB, "goal": {"order": 1}}},
                           ["COMMAND"])
        robot = ActionExecutor(node, goals, server_timeout=60.0)
        robot.start(Command("COMMAND", "robot"), 0.0)        # waits for its server
        robot.destroy()
        assert robot.poll(0.1) == Status.FAILURE
        assert robot.reason == "no action client for COMMAND: the executor was destroyed"
        robot.start(Command("COMMAND", "robot"), 0.2)
        assert robot.poll(0.3) == Status.FAILURE and "destroyed" in robot.reason
    finally:
        node.destroy_node()
