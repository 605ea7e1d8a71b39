"""The ROS 2 node (`tcg_bt.ros.node`) with real rclpy: mostly the node runs as a separate
process, and this test process plays the robot driver and the simulated human over topics (see
`ros_harness`); at the end, node classes inside this process (importable and subclassable, two
nodes with observation lists of their own, two nodes of one name warned about)."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy")

from tests.ros_harness import (ROOT, SPEED, Harness, harness, models, protocol,  # noqa: E402,F401
                         ros, run_session)
from sim_humans import Inspector, Participant  # noqa: E402
import py_trees  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from tcg_bt.bt.actions import SimExecutor  # noqa: E402
from tcg_bt.ros.node import TCGNode  # noqa: E402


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
    h.spin(lambda: h.outcomes, 10)
    assert h.outcomes == [{"session": 1, "outcome": "success", "actions": expected,
                           "reason": f"the model ended the session after {expected[-1]}"}]


def test_packaging_over_topics(harness, models):
    """Inspections ending before, during and after a PICK; the driver gets JSON commands.
    (At 10 simulated s a wall second: the relations decide here, so a stall on a loaded
    machine must not move an inspection's end across a PICK's.)"""
    script = [(0.3, 1.5), (0.3, 5.0), (0.3, 1.5), (0.3, 12.0)]
    expected = protocol("packaging", models["packaging"][1], script)
    assert {"P_DQA", "P_SQA", "P_BOX"} <= set(expected)
    h = harness("packaging", tree="packaging", human=Inspector.scripted(script),
                params={"exit_when_done": True, "command_format": "json"}, speed=SPEED)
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
    # at 2 simulated seconds per wall second the COMMAND lasts seconds of wall time, so a loaded
    # machine still delivers the whole burst inside it (at 10x, late deliveries fell in the PROMPT)
    h = harness("object_naming", human=Participant.scripted(script), params={"exit_when_done": True},
                speed=2.0)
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
    # every number in its range (a rate whose period overflows a timer, NaN, inf, huge), and
    # counts are integers (0.5 used to be read as 0: no limit)
    (["--model", "MODEL", "--ros-args", "-p", "tick_hz:=1e-300"],
     "'tick_hz': must be a number in [0.01, 1000] Hz, got 1e-300"),
    (["--model", "MODEL", "--ros-args", "-p", "diagnostics_hz:=1e-300"],
     "'diagnostics_hz': must be a number in [0.01, 100] Hz"),
    (["--model", "MODEL", "--ros-args", "-p", "diagnostics_hz:=1e300"], "'diagnostics_hz'"),
    (["--model", "MODEL", "--ros-args", "-p", "tick_hz:=.nan"], "'tick_hz': must be a number"),
    (["--model", "MODEL", "--ros-args", "-p", "server_timeout:=.inf"], "'server_timeout'"),
    (["--model", "MODEL", "--ros-args", "-p", "action_timeout:=1e300"],
     "'action_timeout': must be a number in [0, 86400] s"),
    (["--model", "MODEL", "--ros-args", "-p", "time_scale:=1e-300"], "'time_scale'"),
    (["--model", "MODEL", "--ros-args", "-p", "silence_warning:=-1.0"], "'silence_warning'"),
    (["--model", "MODEL", "--ros-args", "-p", "tolerance:=1e300"], "'tolerance'"),
    (["--model", "MODEL", "--ros-args", "-p", "sessions:=0.5"],
     "'sessions': must be an integer in [0, 1000000000] (a count), got 0.5"),
    (["--model", "MODEL", "--ros-args", "-p", "sessions:=-1"], "'sessions'"),
    (["--model", "MODEL", "--ros-args", "-p", "sessions:=1e300"], "'sessions'"),
    # topic names rclpy refuses ended in its traceback (issue 23), now exit 2 naming them
    (["--model", "MODEL", "--ros-args", "-p", "done_topic:=/a//b"],
     "field 'done_topic': must be a ROS topic name"),
    (["--model", "MODEL", "--ros-args", "-p", "observation2_topic:=1x"],
     "field 'observation2_topic': must be a ROS topic name"),
    (["--model", "MODEL", "--ros-args", "-p", "command_topic:=~x"],
     "field 'command_topic': must be a ROS topic name"),
    # a parameter the node does not declare (rclpy would ignore it): the closest one named
    (["--model", "MODEL", "--ros-args", "-p", "action_timout:=3.0"],
     "unknown parameter 'action_timout' (did you mean 'action_timeout'?)"),
    (["--model", "MODEL", "--lifecycle", "--ros-args", "-p", "tick_hertz:=5.0"],
     "unknown parameter 'tick_hertz' (did you mean 'tick_hz'?)"),
    (["--model", "MODEL", "--ros-args", "-p", "zzzz:=1"], "unknown parameter 'zzzz' (known: "),
])
def test_bad_parameters_exit_2(ros, models, args, message):
    args = [str(models["object_naming"][0]) if a == "MODEL" else a for a in args]
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "ros", *args], capture_output=True,
                       text=True, cwd=ROOT, timeout=30,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr, r.stderr


@pytest.mark.realtime
@pytest.mark.parametrize("sig, cli", [(signal.SIGINT, False), (signal.SIGTERM, True)])
def test_signal_shutdown_is_clean(harness, sig, cli):
    """While an action runs: exit 0, no traceback, and the driver is told to stop."""
    h = harness("object_naming", speed=None, cli=cli, durations={"COMMAND": 60.0})
    h.start()
    h.spin(lambda: h.commands, 10)
    if cli:      # a late watcher still gets the last tree snapshot (transient local)
        echo = subprocess.run([sys.executable, "-m", "tcg_bt.programs.topic", "echo", f"{h.base}/tree",
                               "--latched", "--once", "--timeout", "10"], capture_output=True, text=True,
                              cwd=ROOT, timeout=30, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert echo.returncode == 0 and "[TCG t=" in echo.stdout and "COMMAND" in echo.stdout, echo
    h.proc.send_signal(sig)
    assert h.wait_exit(10) == 0, h.output()
    out = h.output()
    assert "Traceback" not in out and "shutting down" in out, out
    assert [c for _, c in h.commands] == ["COMMAND", ""]


# --- latency -------------------------------------------------------------------------------------
@pytest.mark.realtime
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


# --- failure that means failure, outcomes, control ------------------------------------------------
def test_dead_driver_fails_the_session(harness):
    """No done report within action_timeout: the action fails, the stop is sent, the session
    ends as failed with the reason, and no further action is commanded."""
    h = harness("object_naming", driver=False, speed=20.0,
                params={"action_timeout": 1.0, "exit_when_done": True})
    run_session(h)
    assert h.sequence == ["COMMAND"]
    assert [c for _, c in h.commands] == ["COMMAND", ""]
    h.spin(lambda: h.outcomes, 10)
    [o] = h.outcomes
    assert o["session"] == 1 and o["outcome"] == "failed" and o["actions"] == ["COMMAND"]
    assert "no done report for COMMAND" in o["reason"], o


def test_driver_that_goes_away_fails_the_action_at_once(harness):
    h = harness("object_naming", driver=False, speed=SPEED,
                params={"action_timeout": 600.0, "exit_when_done": True})
    h.start()
    h.spin(lambda: h.commands, 20)
    h.node.destroy_subscription(h.command_sub)          # the driver dies during COMMAND
    assert h.wait_exit() == 0, h.output()
    h.spin(lambda: h.outcomes, 10)
    assert h.outcomes[0]["outcome"] == "failed" and "went away" in h.outcomes[0]["reason"]


def test_start_and_stop_services(harness):
    """autostart:=false waits for ~/start; ~/stop ends the session as stopped (the driver is
    told to stop); ~/start again runs another; SIGINT during a session: stopped too."""
    from std_srvs.srv import Trigger
    h = harness("object_naming", speed=SPEED, durations={"COMMAND": 600.0},
                params={"autostart": False, "sessions": 0, "action_timeout": 1200.0})
    h.start()
    t = h.now()
    h.spin(lambda: h.now() > t + 2.0, 20)
    assert h.commands == [] and h.actions == []          # nothing without ~/start
    r = h.call(Trigger, "start")
    assert r.success, r.message
    h.spin(lambda: h.commands, 20)
    assert not h.call(Trigger, "start").success           # already running
    r = h.call(Trigger, "stop")
    assert r.success and "stopped" in r.message, r.message
    h.spin(lambda: len(h.outcomes) >= 1 and len(h.commands) >= 2, 20)
    assert h.outcomes[0]["outcome"] == "stopped" and "~/stop" in h.outcomes[0]["reason"]
    assert [c for _, c in h.commands] == ["COMMAND", ""]
    assert h.call(Trigger, "start").success
    h.spin(lambda: len(h.commands) >= 3, 20)
    h.proc.send_signal(signal.SIGINT)
    assert h.wait_exit(20) == 0, h.output()
    h.spin(lambda: len(h.outcomes) >= 2, 10)
    assert h.outcomes[1]["session"] == 2 and h.outcomes[1]["outcome"] == "stopped"
    assert "SIGINT" in h.outcomes[1]["reason"]


def test_start_always_starts_a_session(harness):
    """sessions:=1 (the default) bounds what autostart runs; a ~/start after it is done still
    starts a session (it used to answer "all 1 sessions are done"), and so does the next."""
    from std_srvs.srv import Trigger
    h = harness("object_naming", speed=20.0, params={"executor": "sim", "time_scale": 0.2})
    h.start(driver=False)
    h.spin(lambda: h.outcomes, 30)
    for n in (2, 3):
        r = h.call(Trigger, "start")
        assert r.success and r.message == f"session {n} starting", r.message
        h.spin(lambda: len(h.outcomes) >= n, 30)
    assert [o["session"] for o in h.outcomes] == [1, 2, 3]
    assert {o["outcome"] for o in h.outcomes} == {"success"}, h.outcomes


@pytest.mark.parametrize("fmt", ["json", "label_id"])
def test_late_done_of_a_stopped_action_is_ignored(harness, fmt):
    """Commands carry an action id; a driver that echoes it has a stopped action's late done
    report (session 1's COMMAND) ignored although session 2's COMMAND runs; the report with
    the running action's id ends it."""
    from std_srvs.srv import Trigger
    h = harness("object_naming", speed=SPEED, driver=False,
                params={"autostart": False, "sessions": 0, "action_timeout": 1200.0,
                        "command_format": fmt})

    def ids():
        out = []
        for _, c in h.commands:
            if c:
                out.append(json.loads(c)["id"] if fmt == "json" else int(c.split("#")[1]))
        return out

    def report(aid, label="COMMAND"):
        h.done_pub.publish(h.String(data=json.dumps({"action": label, "id": aid})
                                    if fmt == "json" else f"{label}#{aid}"))
    h.start()
    assert h.call(Trigger, "start").success
    h.spin(lambda: len(ids()) == 1, 20)
    assert h.call(Trigger, "stop").success
    assert h.call(Trigger, "start").success
    h.spin(lambda: len(ids()) == 2, 20)
    first, second = ids()
    assert second > first
    report(first)                                           # session 1's late report
    t = h.now()
    h.spin(lambda: h.log_has("ignored done report") and h.now() > t + 2.0, 20)
    assert h.sequence == ["COMMAND", "COMMAND"], h.output()   # session 2's COMMAND runs on
    assert f"action {first} is not running (COMMAND#{second} is)" in h.output()
    report(second)                                          # its own report ends it
    h.spin(lambda: len(h.sequence) >= 3, 30)
    assert h.sequence[2] == "PROMPT", h.sequence
    h.spin(lambda: len(ids()) >= 3, 20)                      # PROMPT's command
    third = ids()[2]
    report(second)                                          # a duplicate: PROMPT runs on
    report(third, "COMMAND")                                # the right id, the wrong label
    h.spin(lambda: h.output().count("ignored done report") >= 3, 20)
    assert f"action {second} is not running (PROMPT#{third} is)" in h.output()
    assert f"ignored done report 'COMMAND#{third}'" in h.output() or fmt == "json", h.output()
    t = h.now()
    h.spin(lambda: h.now() > t + 2.0, 20)
    assert h.sequence[3:] == [] and "Traceback" not in h.output(), h.output()


def test_diagnostics(harness):
    """/diagnostics at 1 Hz: state, counts, decision age; a warning when perception is silent."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    h = harness("object_naming", speed=SPEED, durations={"COMMAND": 600.0},
                params={"silence_warning": 5.0, "action_timeout": 1200.0})
    got = []
    h.node.create_subscription(DiagnosticArray, f"{h.ns}/diagnostics",
                               lambda m: got.extend(m.status), 10)
    h.start()
    h.publish("CORRECT")
    h.spin(lambda: any(s.level == DiagnosticStatus.WARN and "perception silent" in s.message
                       for s in got), 60)
    values = {kv.key: kv.value for kv in got[-1].values}
    assert values["state"] == "running" and values["session"] == "1"
    assert values["driver_connected"] == "true" and values["last_decision_age_s"]
    assert int(values["observation_messages"]) >= 1 and "observation_malformed" in values
    assert got[-1].name.startswith("tcg_bt: ") and got[-1].name.endswith("/tcg")


def test_diagnostics_warn_while_waiting_for_clock(harness):
    """use_sim_time and no /clock message yet: WARN saying so (not OK); once /clock runs and
    the driver is there, OK."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    h = harness("object_naming", speed=SPEED, durations={"COMMAND": 600.0},
                params={"action_timeout": 1200.0, "server_timeout": 600.0})
    got = []
    h.node.create_subscription(DiagnosticArray, f"{h.ns}/diagnostics",
                               lambda m: got.extend(m.status), 10)
    h.spin(lambda: len(got) >= 2 and h.ready(driver=True), 30)
    assert got[-1].level == DiagnosticStatus.WARN, got[-1]
    assert "waiting for /clock (use_sim_time)" in got[-1].message, got[-1].message
    values = {kv.key: kv.value for kv in got[-1].values}
    assert values["clock"] == "waiting for /clock", values
    h.start()
    h.spin(lambda: h.commands, 30)
    n = len(got)
    h.spin(lambda: len(got) > n + 1, 30)
    assert got[-1].level == DiagnosticStatus.OK, got[-1]
    assert {kv.key: kv.value for kv in got[-1].values}["clock"] == "sim time"


def test_diagnostics_error_when_the_driver_is_missing_too_long(harness):
    """No driver on the command topic: WARN at first, ERROR after server_timeout s."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    h = harness("object_naming", speed=SPEED, params={"server_timeout": 2.0})
    got = []
    h.node.create_subscription(DiagnosticArray, f"{h.ns}/diagnostics",
                               lambda m: got.extend(m.status), 10)
    h.start(driver=False)
    h.spin(lambda: got and got[-1].level == DiagnosticStatus.ERROR, 30)
    assert f"no driver on {h.base}/command for" in got[-1].message, got[-1].message
    assert "(server_timeout 2 s)" in got[-1].message, got[-1].message
    # before it (as far as this subscriber heard: discovery takes a moment), WARN, never OK
    for status in got[:-1]:
        assert status.level == DiagnosticStatus.WARN and "no driver on" in status.message, status
    assert h.commands == [] and h.actions == []


def test_clock_going_backwards_starts_a_fresh_session(harness):
    """/clock jumps back 500 s during the first session: a warning, the running action is
    stopped, outcome cut, and a fresh session runs to its end (it replaces the cut one)."""
    h = harness("object_naming", speed=20.0, durations={"PROMPT": 600.0},
                params={"exit_when_done": True, "action_timeout": 1200.0})
    h.start()
    h.spin(lambda: len(h.actions) >= 2, 30)                 # COMMAND done, PROMPT running
    h.durations.clear()                                     # from now on the model's durations
    h.t0 -= 500.0
    assert h.wait_exit(60) == 0, h.output()
    out = h.output()
    assert "ROS time jumped back" in out and "Traceback" not in out
    h.spin(lambda: len(h.outcomes) >= 2, 10)
    assert [o["outcome"] for o in h.outcomes] == ["cut", "success"], h.outcomes
    assert "jumped back" in h.outcomes[0]["reason"]
    assert h.outcomes[1]["actions"] == ["COMMAND", "PROMPT", "PROMPT", "PROMPT", "PROMPT", "ABORT"]
    assert "" in [c for _, c in h.commands]                 # the stop of the running PROMPT


def test_waiting_for_clock_is_logged(harness):
    h = harness("object_naming", speed=SPEED)
    h.spin(lambda: h.log_has("waiting for /clock") or h.proc.poll() is not None, 30)
    assert h.proc.poll() is None and "waiting for /clock" in h.output()


# --- params files ---------------------------------------------------------------------------------
@pytest.mark.parametrize("content, message", [
    (None, "cannot read params file"),
    ("tcg:\n  ros__parameters:\n    tick_hz: [1,\n", "not valid YAML"),
    ("- just\n- a list\n", "maps node names"),
    ("tcg:\n  tick_hz: 5\n", "ros__parameters"),
])
def test_bad_params_file_exits_2_naming_it(ros, models, tmp_path, content, message):
    path = tmp_path / "params.yaml"
    if content is not None:
        path.write_text(content)
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "ros", "--model",
                        str(models["object_naming"][0]), "--ros-args", "--params-file", str(path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert str(path) in last and message in last and "Traceback" not in r.stderr, r.stderr


def test_unknown_parameter_in_params_file_exits_2(ros, models, tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("/**:\n  ros__parameters:\n    exit_when_don: true\n")
    r = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "ros", "--model",
                        str(models["object_naming"][0]), "--ros-args", "--params-file", str(path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2, r.stderr
    assert "unknown parameter 'exit_when_don' (did you mean 'exit_when_done'?)" in r.stderr
    assert "Traceback" not in r.stderr, r.stderr


def test_integral_float_count_is_taken(harness):
    """sessions:=2.0 is the count 2 (what a YAML file or a script may write)."""
    h = harness("object_naming", speed=20.0,
                params={"executor": "sim", "time_scale": 0.5, "sessions": 2.0,
                        "exit_when_done": True})
    h.start(driver=False)
    assert h.wait_exit() == 0, h.output()
    assert "session 2 ended: success" in h.output()


def test_good_params_file(harness, tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("/**:\n  ros__parameters:\n    executor: sim\n    time_scale: 0.5\n"
                    "    exit_when_done: true\n")
    h = harness("object_naming", speed=20.0, ros_extra=["--params-file", str(path)])
    h.start(driver=False)
    assert h.wait_exit() == 0, h.output()
    assert h.sequence == ["COMMAND", "PROMPT", "PROMPT", "PROMPT", "PROMPT", "ABORT"]


def test_flood_of_bogus_done_reports_is_rate_limited(harness):
    h = harness("object_naming", speed=SPEED, durations={"COMMAND": 600.0},
                params={"action_timeout": 1200.0})
    h.start()
    h.spin(lambda: h.commands, 20)
    for i in range(2000):
        h.done_pub.publish(h.String(data=f"BOGUS{i % 7}"))
        if i % 100 == 0:
            h.executor.spin_once(timeout_sec=0.001)
    t = time.monotonic()
    h.spin(lambda: time.monotonic() > t + 1.0, 10)
    h.proc.send_signal(signal.SIGINT)
    assert h.wait_exit(20) == 0
    n = h.output().count("ignored done report")
    assert 1 <= n < 100, n


def test_an_action_with_no_driver_fails_after_the_discovery_grace(harness):
    """wait_for_driver:=false and nothing subscribes to the command topic: COMMAND fails once
    driver_grace (1 s) has passed, not after its action_timeout (600 s), with the reason in
    the log, the outcome and /diagnostics (ERROR)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    h = harness("object_naming", speed=SPEED,
                params={"wait_for_driver": False, "action_timeout": 600.0,
                        "server_timeout": 600.0})
    got = []
    h.node.create_subscription(DiagnosticArray, f"{h.ns}/diagnostics",
                               lambda m: got.extend(m.status), 10)
    h.start(driver=False)
    t0 = time.monotonic()
    h.spin(lambda: h.outcomes, 30)
    assert time.monotonic() - t0 < 20
    [o] = h.outcomes
    assert o["outcome"] == "failed" and o["actions"] == ["COMMAND"], o
    assert f"no driver subscribes to {h.base}/command: COMMAND reached nobody within " \
           "driver_grace 1 s" in o["reason"], o
    assert "waits up to 1 s (driver_grace)" in h.output()
    h.spin(lambda: got and got[-1].level == DiagnosticStatus.ERROR
           and "reached nobody" in got[-1].message, 30)
    values = {kv.key: kv.value for kv in got[-1].values}
    assert values["actions_no_driver"] == "1", values


def test_a_driver_discovered_within_the_grace_gets_the_command(harness):
    """The driver subscribes 0.3 s (wall) after COMMAND went to nobody: it is sent again and
    the session runs on."""
    h = harness("object_naming", speed=2.0, human=Participant.scripted("correct"),
                params={"wait_for_driver": False, "driver_grace": 5.0, "exit_when_done": True})
    h.start(driver=False)
    h.spin(lambda: h.log_has("(driver_grace) for one"), 30)
    time.sleep(0.3)
    h.command_sub = h.node.create_subscription(h.String, f"{h.base}/command", h._on_command, 10)
    assert h.wait_exit() == 0, h.output()
    assert h.sequence == ["COMMAND", "REWARD"], h.output()
    assert "sending it again" in h.output()
    assert [c for _, c in h.commands] == ["COMMAND", "REWARD"]


# --- node classes in this process (real rclpy, no spinning needed) ------------------------------
class RecordingNode(TCGNode):
    """A user's subclass: its own executor, and a hook on each session's end."""

    def make_executor(self):
        self.made = SimExecutor(time_scale=100.0)
        return self.made

    def on_session_end(self, outcome):
        self.ended.append(outcome)


@pytest.fixture
def nodes(ros, models):
    made = []

    def make(cls=TCGNode, ns="/a", **params):
        node = cls("tcg", {"model": str(models["object_naming"][0]), "executor": "sim",
                           "autostart": False, **params}, namespace=ns)
        node.ended = []
        made.append(node)
        return node
    yield make
    for n in made:
        n.close()
        n.cleanup()
        n.destroy_node()


def listed(key):
    return py_trees.blackboard.Blackboard.storage.get(key)


def test_two_nodes_do_not_share_observations(nodes):
    a, b = nodes(ns="/a"), nodes(RecordingNode, ns="/b")
    assert a.obs_key == "/tcg/observations" and b.obs_key == "/tcg/b/tcg/observations"
    assert a.selector.observations_key == a.obs_key and b.selector.observations_key == b.obs_key
    assert isinstance(b.robot, SimExecutor) and b.robot is b.made
    for n in (a, b):
        assert n._on_start(None, Trigger.Response()).success and n.book.running
    a._on_observation(String(data="+CORRECT"))
    assert [o.label for o in listed(a.obs_key)] == ["CORRECT"] and listed(b.obs_key) == []
    b._on_stop(None, Trigger.Response())
    assert b.ended == [{"session": 1, "outcome": "stopped", "reason": "stop requested (~/stop)",
                        "actions": ["COMMAND"]}]
    assert a.book.running


def test_an_explicit_key_used_twice_is_an_error(nodes):
    nodes(ns="/a", observations_key="/mine")
    with pytest.raises(ValueError, match="already used by node /a/tcg"):
        nodes(ns="/b", observations_key="/mine")


def test_two_nodes_of_one_name_and_namespace_are_warned_about(nodes):
    """issue 23: two nodes named /a/tcg both commanded one driver, with no warning."""
    import time
    a = nodes(ns="/a")
    assert not a.check_name_taken()
    b = nodes(ns="/a")
    deadline = time.monotonic() + 10.0          # discovery: within a generous bound
    while not (a.check_name_taken() and b.check_name_taken()) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert a.name_taken and b.name_taken
    c = nodes(ns="/c")
    assert not c.check_name_taken()
