"""The ROS 2 node with real rclpy: the node runs as a separate process, this test process
plays the robot driver and the simulated human over topics (and, mostly, drives /clock
so a session of tens of seconds takes a few seconds: use_sim_time)."""
import heapq
import itertools
import json
import os
import random
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")

import rclpy.executors  # noqa: E402
import rclpy.time  # noqa: E402

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

import tcg_bt  # noqa: E402
from sim_humans import Inspector, OperatorConfig, Participant, demonstrate  # noqa: E402
from sim_humans.operator import TRANSITIONS, generate  # noqa: E402
from tcg_bt.replay import replay_one  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEED = 10.0          # simulated seconds per wall second
STEP = 0.002          # wall seconds between /clock messages
T0 = 1000.0           # simulated time at the start


@pytest.fixture(scope="module")
def ros():
    """One rclpy context for this test process, on a domain of its own, local discovery only."""
    os.environ["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ time.time_ns()).randint(1, 100))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    if "HOME" not in os.environ or "ROS_LOG_DIR" not in os.environ:
        os.environ.setdefault("ROS_LOG_DIR", str(Path(os.environ.get("TMPDIR", "/tmp")) / "tcg_roslog"))
    rclpy.init()
    yield
    rclpy.try_shutdown()


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = {}
    folder = tmp_path_factory.mktemp("models")
    for task in ("object_naming", "packaging"):
        model = tcg_bt.learn(generate(task, 60, seed=1), TRANSITIONS[task])
        tcg_bt.save(model, folder / f"{task}.yaml")
        out[task] = (folder / f"{task}.yaml", model)
    return out


def human_for(task, script):
    if task == "object_naming":
        return Participant.scripted(script)
    return Inspector.scripted(script)


def protocol(task, model, script, items=6):
    """The robot actions the task's protocol demands for this scripted human (the operator's
    rules run with the model's mean durations), checked to be what the model reproduces."""
    config = OperatorConfig(durations={a: (n.duration, 0.0) for a, n in model.nodes.items()},
                            react_gap=(0.6, 0.0), timeout_gap=(0.2, 0.0), gap=(0.3, 0.0))
    demo = demonstrate(task, random.Random(0), human_for(task, script), items=items, config=config)
    assert replay_one(model, demo).match, "the model does not reproduce this protocol run"
    return [a.label for a in demo.robot_actions]


class Harness:
    """The node in a subprocess; this process is its driver, its human and (sim) its /clock."""

    def __init__(self, model_path, tree="tcg", params=None, human=None, speed=SPEED,
                 driver=True, durations=None, cli=False):
        self.ns = f"/t{uuid.uuid4().hex[:8]}"
        self.speed = speed
        self.durations = durations or {}
        self.human = human
        if human is not None:
            human.new_session(random.Random(0))
        params = {"tick_hz": 10.0, **(params or {})}
        if speed:
            params["use_sim_time"] = True
        ros_args = ["--ros-args", "-r", f"__ns:={self.ns}", "-r", f"/clock:={self.ns}/clock"]
        for k, v in params.items():
            ros_args += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
        cmd = [sys.executable, "-m", "tcg_bt.cli", "ros"] if cli else [sys.executable, "-m", "tcg_bt.ros"]
        self.log_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"tcg_node{self.ns[1:]}.log"
        self.log = open(self.log_path, "w+")
        self.proc = subprocess.Popen(cmd + ["--model", str(model_path), "--tree", tree] + ros_args,
                                     stdout=self.log, stderr=subprocess.STDOUT, cwd=ROOT,
                                     env={**os.environ, "PYTHONPATH": str(ROOT),
                                          "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"})
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String
        self.String, self.Clock = String, Clock
        self.node = rclpy.create_node("harness", namespace=self.ns)
        self.executor = rclpy.executors.SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.t = T0 if speed else time.time()
        self.wall0 = time.monotonic()
        self.events = []
        self.seq = itertools.count()
        self.actions, self.decisions, self.trees, self.commands = [], [], [], []
        base = f"{self.ns}/tcg"
        self.clock_pub = self.node.create_publisher(Clock, f"{self.ns}/clock", 10) if speed else None
        self.obs_pub = self.node.create_publisher(String, f"{base}/observation", 1000)
        self.done_pub = self.node.create_publisher(String, f"{base}/done", 10)
        sub = self.node.create_subscription
        sub(String, f"{base}/action", lambda m: self.actions.append((self.now(), m.data)), 100)
        sub(String, f"{base}/decision", lambda m: self.decisions.append(m.data), 100)
        sub(String, f"{base}/tree", lambda m: self.trees.append(m.data),
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE))
        self.base, self.driver = base, driver
        self.clock_on = False

    # --- time and events ----------------------------------------------------------------------
    def now(self):
        return self.t

    def at(self, t, fn):
        heapq.heappush(self.events, (t, next(self.seq), fn))

    def publish(self, data):
        self.obs_pub.publish(self.String(data=data))

    def spin(self, until, timeout=30.0):
        """Advance time and run events until `until()` or the wall timeout (then fail)."""
        end = time.monotonic() + timeout
        while not until():
            if time.monotonic() > end:
                pytest.fail(f"timed out; node log:\n{self.output()}")
            if self.speed and self.clock_on:
                self.t = T0 + self.speed * (time.monotonic() - self.wall0)
                ns = int(self.t * 1e9)
                self.clock_pub.publish(self.Clock(clock=rclpy.time.Time(nanoseconds=ns).to_msg()))
            elif not self.speed:
                self.t = time.time()
            while self.events and self.events[0][0] <= self.t:
                heapq.heappop(self.events)[2]()
            self.executor.spin_once(timeout_sec=STEP)

    def ready(self, driver=True):
        return bool(self.trees) and self.obs_pub.get_subscription_count() > 0 \
            and (not driver or self.done_pub.get_subscription_count() > 0) \
            and self.node.count_publishers(f"{self.base}/action") > 0

    def start(self, timeout=20.0, driver=True):
        """Wait until the node is up and connected, then start /clock (sim time) and appear
        as its driver: the session starts."""
        self.spin(lambda: self.ready(driver) or self.proc.poll() is not None, timeout)
        assert self.proc.poll() is None, self.output()
        time.sleep(0.1)       # discovery is per endpoint: let the last ones match too
        self.wall0, self.clock_on = time.monotonic(), True
        if driver:
            self.node.create_subscription(self.String, f"{self.base}/command", self._on_command, 10)
        return self

    # --- the robot driver and the human -----------------------------------------------------
    def _on_command(self, msg):
        t, label = self.now(), msg.data
        self.commands.append((t, label))
        if not label:
            self.events = [e for e in self.events if getattr(e[2], "done", None) is None]
            heapq.heapify(self.events)
            return
        if label.startswith("{"):
            label = json.loads(label)["action"]
        dur = self.durations.get(label, self.model_duration(label))
        if self.driver:
            def done(label=label):
                self.done_pub.publish(self.String(data=label))
                self.done_times.append((self.now(), label))
            done.done = label
            self.at(t + dur, done)
        if self.human is not None:
            for r in self.human.respond(label, t, t + dur):
                self.at(r.start, lambda lab=r.label: self.publish(lab))
                self.at(r.end, lambda: self.publish(""))

    done_times = None

    def model_duration(self, label):
        return self.model.nodes[label].duration

    # --- results ----------------------------------------------------------------------------
    def wait_exit(self, timeout=60.0):
        self.spin(lambda: self.proc.poll() is not None, timeout)
        for _ in range(20):         # the last messages
            self.executor.spin_once(timeout_sec=0.005)
        return self.proc.returncode

    def output(self):
        self.log.flush()
        return self.log_path.read_text()

    @property
    def sequence(self):
        return [a for _, a in self.actions]

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self.executor.shutdown()
        self.node.destroy_node()
        self.log.close()


@pytest.fixture
def harness(ros, models):
    made = []

    def make(task="object_naming", **kwargs):
        path, model = models[task]
        h = Harness(path, **kwargs)
        h.model, h.done_times = model, []
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


def run_session(h):
    h.start()
    assert h.wait_exit() == 0, h.output()
    out = h.output()
    assert "Traceback" not in out, out
    return out


# --- the protocol over topics ------------------------------------------------------------------
@pytest.mark.parametrize("script", [
    "correct",                                            # COMMAND, REWARD
    pytest.param("incorrect, silent, incorrect, silent, silent",  # never correct: 4 PROMPTs, ABORT
                 id="never-correct"),
    "silent, incorrect, correct@overlap",                 # a CORRECT overlapping the 2nd PROMPT
])
def test_object_naming_over_topics(harness, models, script):
    expected = protocol("object_naming", models["object_naming"][1], script)
    h = harness("object_naming", tree="object_naming", human=Participant.scripted(script),
                params={"exit_when_done": True}, speed=20.0 if script.count(",") > 2 else SPEED)
    run_session(h)
    assert h.sequence == expected
    assert [c for _, c in h.commands if c] == expected       # what the driver was told
    assert len(h.decisions) == len(expected) + 1 and "END" in h.decisions[-1]
    assert "REWARD" in h.trees[-1] and "[TCG t=" in h.trees[-1]


def test_packaging_over_topics(harness, models):
    """Inspections ending before, during and after a PICK; the driver gets JSON commands."""
    script = [(0.3, 1.5), (0.3, 5.0), (0.3, 1.5), (0.3, 12.0)]
    expected = protocol("packaging", models["packaging"][1], script)
    assert {"P_DQA", "P_SQA", "P_BOX"} <= set(expected)
    h = harness("packaging", tree="packaging", human=Inspector.scripted(script),
                params={"exit_when_done": True, "command_format": "json"}, speed=20.0)
    run_session(h)
    assert h.sequence == expected
    commands = [json.loads(c) for _, c in h.commands]
    assert [c["action"] for c in commands] == expected
    assert commands[0]["robot"] == "sawyer" and commands[0]["motion"] == "reach_pick_item"


def test_driver_that_never_reports_done(harness, models):
    """action_timeout_means:=done (the old behaviour): without done reports every action ends
    after action_timeout (and the TCG goes on)."""
    h = harness("object_naming", driver=False, speed=20.0,
                params={"action_timeout": 1.0, "exit_when_done": True,
                        "action_timeout_means": "done"})
    run_session(h)
    assert h.sequence == ["COMMAND", "PROMPT", "PROMPT", "PROMPT", "PROMPT", "ABORT"]
    assert h.output().count("no done report for") == 6


def test_sim_executor_generic_tree_two_sessions(harness, models):
    """executor:=sim needs no driver; the generic tree works for any model; sessions:=2."""
    h = harness("object_naming", speed=20.0, human=None,
                params={"executor": "sim", "time_scale": 0.5, "sessions": 2,
                        "exit_when_done": True})
    h.start(driver=False)
    assert h.wait_exit() == 0, h.output()
    assert h.sequence == 2 * ["COMMAND", "PROMPT", "PROMPT", "PROMPT", "PROMPT", "ABORT"]
    assert "session 2 ended: success" in h.output()


# --- bad input ------------------------------------------------------------------------------
MALFORMED = ["{not json", '{"label": 3, "event": "onset"}', '{"label": "CORRECT"}', "+", "-CORRECT",
             "two words", "x" * 5000, "REWARD", "+PICK", '{"label": "CORRECT", "event": "onset", '
             '"confidence": 7}']


def test_malformed_and_unexpected_messages_are_ignored(harness, models):
    script = "incorrect, correct"
    expected = protocol("object_naming", models["object_naming"][1], script)
    h = harness("object_naming", human=Participant.scripted(script), params={"exit_when_done": True})
    h.start()
    for i, data in enumerate(MALFORMED):                        # before and during the session
        h.at(h.now() + 0.1 * i, lambda d=data: h.publish(d))
    h.at(h.now() + 0.5, lambda: h.done_pub.publish(h.String(data="PROMPT")))     # not running
    h.at(h.now() + 0.6, lambda: h.done_pub.publish(h.String(data="garbage \x01")))
    assert h.wait_exit() == 0, h.output()
    out = h.output()
    assert h.sequence == expected, out
    assert "Traceback" not in out
    assert out.count("ignored malformed observation") == 8, out
    assert out.count("not a transition of the model") == 2, out
    assert out.count("ignored done report") >= 2, out


def test_burst(harness, models):
    """Hundreds of messages at once are all taken (none lost, nothing stalls)."""
    script = "silent, correct"
    h = harness("object_naming", human=Participant.scripted(script), params={"exit_when_done": True})
    h.start()
    n = 300     # FastDDS shared memory queues 512 messages a port; more in one go are resent later

    def burst():
        for i in range(n // 2):
            h.publish("+INCORRECT")
            h.publish("-INCORRECT")
    h.at(h.now() + 1.0, burst)       # during the COMMAND: a flickering INCORRECT detector
    assert h.wait_exit() == 0, h.output()
    out = h.output()
    assert h.sequence == ["COMMAND", "PROMPT", "REWARD"], out
    assert f"{n + 2} observation messages" in out, out     # the burst and the CORRECT


# --- parameters and shutdown ---------------------------------------------------------------------
@pytest.mark.parametrize("args, message", [
    (["--model", "/nonexistent/model.yaml"], "cannot read model"),
    ([], "no model given"),
    (["--model", "MODEL", "--ros-args", "-p", "tick_hz:=abc"], "'tick_hz': must be a number"),
    (["--model", "MODEL", "--tree", "nope"], "no such tree"),
    (["--model", "MODEL", "--ros-args", "-p", "fallback:=DANCE"], "fallback 'DANCE'"),
    (["--model", "MODEL", "--ros-args", "-p", "tick_hz:=0"], "tick_hz"),
])
def test_bad_parameters_exit_2(ros, models, args, message):
    args = [str(models["object_naming"][0]) if a == "MODEL" else a for a in args]
    r = subprocess.run([sys.executable, "-m", "tcg_bt.cli", "ros", *args], capture_output=True,
                       text=True, cwd=ROOT, timeout=30,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("sig, cli", [(signal.SIGINT, False), (signal.SIGTERM, True)])
def test_signal_shutdown_is_clean(harness, sig, cli):
    """While an action runs: exit 0, no traceback, and the driver is told to stop."""
    h = harness("object_naming", speed=None, cli=cli, durations={"COMMAND": 60.0})
    h.start()
    h.spin(lambda: h.commands, 10)
    if cli:      # a late watcher still gets the last tree snapshot (transient local)
        echo = subprocess.run([sys.executable, "-m", "tcg_bt.ros.topic", "echo", f"{h.base}/tree",
                               "--latched", "--once", "--timeout", "10"], capture_output=True, text=True,
                              cwd=ROOT, timeout=30, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert echo.returncode == 0 and "[TCG t=" in echo.stdout and "COMMAND" in echo.stdout, echo
    h.proc.send_signal(sig)
    assert h.wait_exit(10) == 0, h.output()
    out = h.output()
    assert "Traceback" not in out and "shutting down" in out, out
    assert [c for _, c in h.commands] == ["COMMAND", ""]


# --- latency -------------------------------------------------------------------------------------
def test_latency(harness, models):
    """Real time, tick_hz 2: how long after its deadline a decision reaches another process.

    Printed, not asserted (run with -s to see it). Without the one-shot deadline timer
    it would be up to a tick period (500 ms) plus transport."""
    model = models["object_naming"][1]
    h = harness("object_naming", speed=None, params={"tick_hz": 2.0, "exit_when_done": True},
                durations={"COMMAND": 0.3, "PROMPT": 0.3, "REWARD": 0.2})
    sent = {}
    h.start()
    h.spin(lambda: h.done_times, 10)                    # COMMAND done; answer INCORRECT
    t = h.now()
    h.at(t + 0.1, lambda: h.publish("INCORRECT"))
    h.at(t + 0.3, lambda: (h.publish(""), sent.__setitem__("off1", h.now())))
    h.spin(lambda: len(h.actions) >= 2, 10)
    obs_latency = h.actions[1][0] - (sent["off1"] + model.trigger_wait[("COMMAND", "INCORRECT")])
    h.spin(lambda: len(h.done_times) >= 2, 10)          # PROMPT done; silence: timeout
    t_done = h.done_times[1][0]
    h.spin(lambda: len(h.actions) >= 3, 10)
    timeout_latency = h.actions[2][0] - (t_done + model.nodes["PROMPT"].timeout)
    assert h.sequence[:3] == ["COMMAND", "PROMPT", "PROMPT"]
    h.proc.send_signal(signal.SIGINT)
    assert h.wait_exit(10) == 0
    print(f"\nlatency deadline -> action in another process (tick period 500 ms): "
          f"after an observation {1000 * obs_latency:.1f} ms, after a timeout "
          f"{1000 * timeout_latency:.1f} ms")
