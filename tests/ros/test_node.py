"""The ROS 2 node with real rclpy: the node runs as a separate process, this test process
plays the robot driver and the simulated human over topics (see `ros_harness`)."""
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


def test_done_report_forms():
    from tcg_bt.ros.executor import BadReport, parse_done
    assert parse_done("COMMAND") == ("COMMAND", False, None)
    assert parse_done(" !PROMPT ") == ("PROMPT", True, None)
    assert parse_done("COMMAND#12") == ("COMMAND", False, 12)
    assert parse_done("!PROMPT#3") == ("PROMPT", True, 3)
    assert parse_done('{"action": "A", "id": 4}') == ("A", False, 4)
    assert parse_done('{"action": "A", "failed": true}') == ("A", True, None)
    for bad in ["A#x", "A#\u00b2", "A#" + "9" * 30, '{"action": 1}', '{"action": "A", "id": true}',
                '{"action": "A", "id": 1e400}', '{"action": "A", "more": 1}', "{bad",
                '{"action": "A", "id": ' + "9" * 5000 + "}", "x" * 5000]:
        with pytest.raises(BadReport):
            parse_done(bad)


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


def test_lifecycle_transitions(harness):
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    h = harness("object_naming", speed=20.0, extra=["--lifecycle"],       # COMMAND lasts 280 s
                params={"executor": "sim", "sessions": 0, "time_scale": 100.0})
    h.clock_start()

    def change(transition):
        return h.call(ChangeState, "change_state",
                      ChangeState.Request(transition=Transition(id=transition))).success

    assert h.call(GetState, "get_state").current_state.id == State.PRIMARY_STATE_UNCONFIGURED
    t = h.now()
    h.spin(lambda: h.now() > t + 2.0, 20)
    assert h.actions == [] and h.trees == []                 # nothing before configure
    assert change(Transition.TRANSITION_CONFIGURE)
    h.spin(lambda: h.trees, 20)                              # the tree is built
    t = h.now()
    h.spin(lambda: h.now() > t + 2.0, 20)
    assert h.actions == []                                   # configured, not ticking
    assert change(Transition.TRANSITION_ACTIVATE)
    h.spin(lambda: len(h.actions) >= 1, 30)
    assert change(Transition.TRANSITION_DEACTIVATE)
    h.spin(lambda: h.outcomes, 20)
    assert h.outcomes[0]["outcome"] == "stopped" and h.outcomes[0]["reason"] == "deactivated"
    n = len(h.actions)
    t = h.now()
    h.spin(lambda: h.now() > t + 2.0, 20)
    assert len(h.actions) == n                               # inactive: no ticking
    assert change(Transition.TRANSITION_CLEANUP)
    assert h.call(GetState, "get_state").current_state.id == State.PRIMARY_STATE_UNCONFIGURED
    assert change(Transition.TRANSITION_CONFIGURE) and change(Transition.TRANSITION_ACTIVATE)
    h.spin(lambda: len(h.actions) >= n + 1, 30)              # configured again: a new session
    assert change(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert h.wait_exit(20) == 0, h.output()
    assert "Traceback" not in h.output()


# every transition id rcl knows (primary, the callbacks' results, create/destroy), and junk ids
ALL_TRANSITIONS = [0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 11, 12, 20, 21, 22, 30, 31, 32, 40, 41, 42,
                   50, 51, 52, 60, 61, 62, 97, 98, 99, 200, 255]
VALID = {1: {1, 5}, 2: {2, 3, 6}, 3: {4, 7}}      # primary state -> transitions valid from it


class Lifecycle:
    """Persistent ChangeState/GetState clients of the harness node (one discovery each)."""

    def __init__(self, h):
        from lifecycle_msgs.srv import ChangeState, GetState
        self.h, self.ChangeState, self.GetState = h, ChangeState, GetState
        self.change_client = h.node.create_client(ChangeState, f"{h.base}/change_state")
        self.get_client = h.node.create_client(GetState, f"{h.base}/get_state")
        h.spin(lambda: self.change_client.service_is_ready() and self.get_client.service_is_ready()
               or h.proc.poll() is not None, 30)
        assert h.proc.poll() is None, h.output()

    def _call(self, client, request):
        future = client.call_async(request)
        self.h.spin(lambda: future.done() or self.h.proc.poll() is not None, 30)
        assert self.h.proc.poll() is None, f"the node died:\n{self.h.output()}"
        return future.result()

    def change(self, tid=0, label=""):
        from lifecycle_msgs.msg import Transition
        return self._call(self.change_client, self.ChangeState.Request(
            transition=Transition(id=tid, label=label))).success

    def state(self):
        return self._call(self.get_client, self.GetState.Request()).current_state.id


def test_lifecycle_invalid_transitions_are_refused(harness):
    """From each primary state, every transition that is not valid there (by id or by label)
    is answered with success false and a warning; the node lives on in the same state, and
    the valid ones still work: unconfigured -> inactive -> active -> inactive -> unconfigured
    -> inactive -> finalized (exit 0)."""
    h = harness("object_naming", speed=20.0, extra=["--lifecycle"],
                params={"executor": "sim", "sessions": 0, "time_scale": 100.0})
    h.clock_start()
    lc = Lifecycle(h)

    def refuse_all_invalid(state):
        assert lc.state() == state
        for tid in ALL_TRANSITIONS:
            if tid not in VALID[state]:
                assert not lc.change(tid), (state, tid)
                assert lc.state() == state, (state, tid)
        labels = {1: ("configure", "shutdown"), 2: ("cleanup", "activate", "shutdown"),
                  3: ("deactivate", "shutdown")}[state]
        for label in ("configure", "cleanup", "activate", "deactivate", "create", "destroy",
                      "bogus", "transition_success", "x" * 300):
            if label not in labels:
                assert not lc.change(label=label), (state, label)
                assert lc.state() == state, (state, label)

    refuse_all_invalid(1)
    assert lc.change(1) and lc.state() == 2                   # configure
    refuse_all_invalid(2)
    assert lc.change(label="activate") and lc.state() == 3
    refuse_all_invalid(3)
    h.spin(lambda: h.actions, 30)                              # active: it ticks
    assert lc.change(4) and lc.state() == 2                   # deactivate
    assert lc.change(label="cleanup") and lc.state() == 1
    assert lc.change(1) and lc.state() == 2
    assert lc.change(label="shutdown")                        # inactive -> finalized
    assert h.wait_exit(20) == 0, h.output()
    out = h.output()
    assert "Traceback" not in out and "RCLError" not in out, out
    assert "refused lifecycle transition '3': not valid from state 'unconfigured'" in out, out
    assert "refused lifecycle transition 'bogus'" in out, out


@pytest.mark.parametrize("steps", [(), (1,), (1, 3)], ids=["unconfigured", "inactive", "active"])
def test_lifecycle_shutdown_from_every_state(harness, steps):
    """The shutdown transition valid in each primary state finalizes the node: exit 0."""
    h = harness("object_naming", speed=20.0, extra=["--lifecycle"],
                params={"executor": "sim", "sessions": 0, "time_scale": 100.0})
    h.clock_start()
    lc = Lifecycle(h)
    for tid in steps:
        assert lc.change(tid)
    assert lc.change({(): 5, (1,): 6, (1, 3): 7}[steps])
    assert h.wait_exit(20) == 0, h.output()
    assert "Traceback" not in h.output()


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
