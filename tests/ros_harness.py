"""The harness of the ROS 2 node tests (not a test module): the node runs as a separate
process, the test process plays the robot driver and the simulated human over topics (and,
mostly, drives /clock so a session of tens of seconds takes a few seconds: use_sim_time).

Every test process gets a ROS domain of its own (random), localhost-only discovery, and its
logs in pytest's temporary folder (nothing is left in /tmp)."""
import heapq
import itertools
import json
import os
import random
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
# how the simulated human's responses reach the node (Harness.perceive): level (label at the
# start, "" at the end), oneshot (the bare label once, at the end), json_times (start/end in
# ROS seconds, at the end), json_duration, json_complete (no timing), vision (the label at
# vision_hz, then ""), vision_stops (the label at vision_hz, then nothing)
PERCEPTION = ("level", "oneshot", "json_times", "json_duration", "json_complete", "vision",
              "vision_stops")


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """One rclpy context for this test process (made once, shared by the ROS test modules), on
    a domain of its own, local discovery only, ROS logs in pytest's temporary folder."""
    if not rclpy.ok():
        os.environ["ROS_DOMAIN_ID"] = str(random.Random(os.getpid() ^ time.time_ns()).randint(1, 100))
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        os.environ["ROS_LOG_DIR"] = str(tmp_path_factory.mktemp("roslog"))
        rclpy.init()
    yield


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    out = {}
    folder = tmp_path_factory.mktemp("models")
    for task in ("object_naming", "packaging"):
        model = tcg_bt.learn(generate(task, 60, seed=1), TRANSITIONS[task])
        tcg_bt.save_model(model, folder / f"{task}.yaml")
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
                 driver=True, durations=None, cli=False, log_dir=None, extra=(), ros_extra=(),
                 perception="level", speech_topic=None, vision_hz=30.0, model_arg=True):
        """`perception`: how the human's responses are published (`PERCEPTION`); a speech
        form goes to `speech_topic` (relative to the node) when given, else ~/observation."""
        self.ns = f"/t{uuid.uuid4().hex[:8]}"
        self.perception, self.vision_hz = perception, vision_hz
        self.new_session_on, self.plans = None, []     # a human per session (see sessions)
        self.speed = speed
        self.durations = durations or {}
        self.human = human
        if human is not None:
            human.new_session(random.Random(0))
        params = {"tick_hz": 10.0, **(params or {})}
        if speed:
            params["use_sim_time"] = True
        ros_args = ["--ros-args", "-r", f"__ns:={self.ns}", "-r", f"/clock:={self.ns}/clock",
                    "-r", f"/diagnostics:={self.ns}/diagnostics", *ros_extra]
        for k, v in params.items():
            ros_args += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
        cmd = [sys.executable, "-m", "tcg_bt.programs.cli", "ros"] if cli else [sys.executable, "-m", "tcg_bt.programs.ros"]
        self.log_path = Path(log_dir) / f"tcg_node{self.ns[1:]}.log"
        self.log = open(self.log_path, "w+")
        model = ["--model", str(model_path)] if model_arg else []
        self.proc = subprocess.Popen(cmd + [*model, "--tree", tree, *extra]
                                     + ros_args,
                                     stdout=self.log, stderr=subprocess.STDOUT, cwd=ROOT,
                                     env={**os.environ, "PYTHONPATH": str(ROOT),
                                          "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"})
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String
        self.String, self.Clock = String, Clock
        self.node = rclpy.create_node("harness", namespace=self.ns)
        self.executor = rclpy.executors.SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.t0 = T0
        self.t = T0 if speed else time.time()
        self.wall0 = time.monotonic()
        self.events = []
        self.seq = itertools.count()
        self.actions, self.decisions, self.trees, self.commands = [], [], [], []
        base = f"{self.ns}/tcg"
        self.clock_pub = self.node.create_publisher(Clock, f"{self.ns}/clock", 10) if speed else None
        self.obs_pub = self.node.create_publisher(String, f"{base}/observation", 1000)
        self.done_pub = self.node.create_publisher(String, f"{base}/done", 10)
        self.speech_pub = self.node.create_publisher(String, f"{base}/{speech_topic}", 1000) \
            if speech_topic else self.obs_pub
        sub = self.node.create_subscription
        sub(String, f"{base}/action", lambda m: self.actions.append((self.now(), m.data)), 100)
        sub(String, f"{base}/decision", lambda m: self.decisions.append(m.data), 100)
        sub(String, f"{base}/tree", lambda m: self.trees.append(m.data),
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       reliability=ReliabilityPolicy.RELIABLE))
        self.outcomes = []
        sub(String, f"{base}/outcome", lambda m: self.outcomes.append(json.loads(m.data)),
            QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL,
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
                self.t = self.t0 + self.speed * (time.monotonic() - self.wall0)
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
            self.command_sub = self.node.create_subscription(self.String, f"{self.base}/command",
                                                             self._on_command, 10)
        return self

    def clock_start(self):
        """Start /clock now (sim time) without waiting for the node (a lifecycle node)."""
        self.wall0, self.clock_on = time.monotonic(), True

    def call(self, srv_type, name, request=None, timeout=30.0):
        """Call a service of the node (name relative to its base) and return the response."""
        client = self.node.create_client(srv_type, f"{self.base}/{name}")
        try:
            self.spin(lambda: client.service_is_ready() or self.proc.poll() is not None, timeout)
            assert self.proc.poll() is None, self.output()
            future = client.call_async(request if request is not None else srv_type.Request())
            self.spin(future.done, timeout)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def triggers(self, timeout=30.0):
        """(start, stop): calls of the node's ~/start and ~/stop through persistent clients
        (one discovery each), each returning the response; the node must be alive."""
        from std_srvs.srv import Trigger
        clients = [self.node.create_client(Trigger, f"{self.base}/{name}")
                   for name in ("start", "stop")]
        self.spin(lambda: all(c.service_is_ready() for c in clients)
                  or self.proc.poll() is not None, timeout)

        def caller(client):
            def call():
                future = client.call_async(Trigger.Request())
                self.spin(lambda: future.done() or self.proc.poll() is not None, timeout)
                assert self.proc.poll() is None, f"the node died:\n{self.output()}"
                return future.result()
            return call
        return tuple(caller(c) for c in clients)

    def log_has(self, text):
        return text in self.output()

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
        label = label.split("#")[0]          # command_format label_id: LABEL#ID
        dur = self.durations.get(label, self.model_duration(label))
        if self.human is not None and label == self.new_session_on:    # a session's first action
            self.plans.append(self.human.new_session(random.Random(len(self.plans))))
        if self.driver:
            def done(label=label):
                self.done_pub.publish(self.String(data=label))
                self.done_times.append((self.now(), label))
            done.done = label
            self.at(t + dur, done)
        if self.human is not None:
            for r in self.human.respond(label, t, t + dur):
                self.perceive(r.label, r.start, r.end)

    def perceive(self, label, start, end):
        """Publish one response the way `self.perception` says (see PERCEPTION)."""
        how = self.perception
        speak = lambda data: self.speech_pub.publish(self.String(data=data))  # noqa: E731
        if how == "level":
            self.at(start, lambda: self.publish(label))
            self.at(end, lambda: self.publish(""))
        elif how == "oneshot":
            self.at(end, lambda: speak(label))
        elif how == "json_times":
            self.at(end, lambda: speak(json.dumps({"label": label, "start": start, "end": end,
                                                   "source": "speech"})))
        elif how == "json_duration":
            self.at(end, lambda: speak(json.dumps({"label": label, "duration": end - start})))
        elif how == "json_complete":
            self.at(end, lambda: speak(json.dumps({"label": label, "event": "complete",
                                                   "source": "speech"})))
        elif how in ("vision", "vision_stops"):
            step = 1.0 / self.vision_hz
            n = max(1, int((end - start) / step))
            for i in range(n + 1):
                self.at(start + i * step, lambda: self.publish(label))
            if how == "vision":
                self.at(end, lambda: self.publish(""))
        else:
            raise ValueError(how)

    def vision_blanks(self, until):
        """A vision detector publishing "" at vision_hz (it sees nothing) up to time `until`."""
        step = 1.0 / self.vision_hz

        def blank():
            self.publish("")
            if self.now() + step < until:
                self.at(self.now() + step, blank)
        self.at(self.now(), blank)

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
def harness(ros, models, tmp_path):
    made = []

    def make(task="object_naming", **kwargs):
        path, model = models[task]
        h = Harness(path, log_dir=tmp_path, **kwargs)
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


