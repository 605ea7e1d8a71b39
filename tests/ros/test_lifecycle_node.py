"""The managed node (`tcg_bt.ros.lifecycle_node`, ``--lifecycle``) in another process: its
transitions in order, every invalid transition (by id and by label) refused in every state with
the node alive, shutdown from every state, and a node nothing can kill (issue 25): random
requests in random states. Every lifecycle ChangeState, ``~/start`` and ``~/stop`` is answered,
with success exactly when the request is valid in the node's state, and bad messages on the
observation and done topics are ignored; the node never dies and its state is always one of the
primary states."""
import json

import pytest

rclpy = pytest.importorskip("rclpy")
hypothesis = pytest.importorskip("hypothesis")

from hypothesis import strategies as st  # noqa: E402

from tests.ros_harness import harness, models, ros  # noqa: E402,F401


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


SHUTDOWN = {5, 6, 7}      # they end the node: sent once, at the end
LABELS = {1: {"configure": 2}, 2: {"cleanup": 1, "activate": 3}, 3: {"deactivate": 2}}
TO = {1: 2, 2: 1, 3: 3, 4: 2}          # transition id -> primary state after it

junk = st.one_of(
    st.text(max_size=40), st.sampled_from(["", "CORRECT", "INCORRECT", "+CORRECT", "-",
                                           "COMMAND", "!PROMPT", "PROMPT#7", "x" * 3000]),
    st.fixed_dictionaries({}, optional={
        "label": st.one_of(st.sampled_from(["CORRECT", "COMMAND", ""]), st.integers()),
        "action": st.sampled_from(["COMMAND", "PROMPT", 3]),
        "event": st.sampled_from(["onset", "offset", "complete", "?"]),
        "id": st.one_of(st.integers(-2, 10 ** 30), st.text(max_size=3), st.booleans()),
        "start": st.floats(allow_nan=True), "end": st.floats(allow_infinity=True),
        "duration": st.floats(-1, 1e300), "failed": st.booleans(),
        "source": st.text(max_size=5)}).map(json.dumps))
request = st.one_of(
    st.tuples(st.just("change"), st.sampled_from([t for t in ALL_TRANSITIONS
                                                   if t not in SHUTDOWN])),
    st.tuples(st.just("label"), st.sampled_from(["configure", "cleanup", "activate",
                                                 "deactivate", "create", "destroy", "bogus",
                                                 "", "x" * 300])),
    st.tuples(st.just("start"), st.none()), st.tuples(st.just("stop"), st.none()),
    st.tuples(st.just("observation"), junk), st.tuples(st.just("done"), junk))


def test_random_requests_in_random_states_never_kill_the_node(harness):
    h = harness("object_naming", speed=20.0, extra=["--lifecycle"],
                params={"sessions": 0, "autostart": False, "action_timeout": 30.0,
                        "driver_grace": 0.5, "server_timeout": 30.0})
    h.clock_start()
    h.command_sub = h.node.create_subscription(h.String, f"{h.base}/command", h._on_command, 10)
    lc = Lifecycle(h)
    start, stop = h.triggers()

    def go_to(state):
        """unconfigured (1) -> inactive (2) -> active (3), or back, by valid transitions"""
        while lc.state() != state:
            now = lc.state()
            assert lc.change({(1, 2): 1, (1, 3): 1, (2, 3): 3, (2, 1): 2, (3, 2): 4,
                              (3, 1): 4}[now, state])

    @hypothesis.settings(max_examples=25, deadline=None, database=None,
                         suppress_health_check=list(hypothesis.HealthCheck))
    @hypothesis.given(st.sampled_from([1, 2, 3]), st.lists(request, min_size=1, max_size=12))
    def check(first, requests):
        go_to(first)
        for kind, arg in requests:
            state = lc.state()
            assert state in VALID, state
            if kind == "change":
                assert lc.change(arg) == (arg in VALID[state]), (state, arg)
                assert lc.state() == (TO[arg] if arg in VALID[state] else state), (state, arg)
            elif kind == "label":
                ok = arg in LABELS[state]
                assert lc.change(label=arg) == ok, (state, arg)
                assert lc.state() == (LABELS[state][arg] if ok else state), (state, arg)
            elif kind == "start":
                r = start()
                if state != 3:
                    assert not r.success and "not active" in r.message, (state, r.message)
            elif kind == "stop":
                assert stop().success                  # nothing to stop is fine too
            else:
                (h.obs_pub if kind == "observation" else h.done_pub).publish(h.String(data=arg))
                h.executor.spin_once(timeout_sec=0.01)
        assert h.proc.poll() is None, h.output()
    check()
    # the node still works: configured and active, a session runs; then it shuts down cleanly
    go_to(3)
    stop()
    n = len(h.commands)
    assert start().success
    h.spin(lambda: len(h.commands) > n, 30)
    assert lc.change(label="shutdown")
    assert h.wait_exit(30) == 0, h.output()
    out = h.output()
    assert "Traceback" not in out and "RCLError" not in out, out
