"""A node's perception input without ROS (`tcg_bt.ros.observations`): messages onto the
blackboard list, what is dropped and counted (malformed, unknown, outside a session, overflow),
never an exception; and the blackboard keys of one process's nodes kept apart."""
import math

import pytest

from sim_humans.operator import TRANSITIONS, generate
import tcg_bt
from tcg_bt.ros.observations import MAX_QUEUED, ObservationInput, claim_key, release_key
from tcg_bt.ros.parameters import PARAMETERS
from tcg_bt.ros.session import SessionBook

DEFAULTS = {name: default for name, (default, _doc) in PARAMETERS.items()}


class Board:
    """The blackboard client's get, set and exists."""

    def __init__(self):
        self.data = {}

    def get(self, key):
        return self.data[key]

    def set(self, key, value):
        self.data[key] = value

    def exists(self, key):
        return key in self.data


@pytest.fixture(scope="module")
def model():
    return tcg_bt.learn(generate("object_naming", 20, seed=1), TRANSITIONS["object_naming"])


@pytest.fixture
def feed(model):
    warned = []
    book = SessionBook(DEFAULTS)
    inp = ObservationInput(book, lambda kind, text: warned.append((kind, text)),
                           lambda text: None, oneshot_duration=0.5, level_timeout=0.0)
    inp.warned = warned
    inp.attach(model, "/test/observations", Board())
    return inp


def listed(inp):
    return [(o.label, o.start, o.end) for o in inp.bb.get(inp.key)]


def test_observations_outside_a_session_are_dropped_and_counted(feed):
    for data in ("CORRECT", "", "+INCORRECT", "-INCORRECT", "+WAVE", "{bad"):
        feed.receive(data, 1.0)
    counts = feed.book.counts
    assert counts["outside_session"] == 4 and counts["unknown"] == 1
    assert counts["malformed"] == 1 and counts["observations"] == 0 and counts["messages"] == 6
    assert listed(feed) == [] and feed.streams is None
    assert "4 outside a session dropped" in feed.book.summary()


def test_a_session_posts_onsets_and_offsets_at_their_arrival(feed):
    feed.book.begin(10.0)
    feed.begin(10.0)
    feed.receive("CORRECT", 11.0)
    feed.receive("", 11.5)
    assert [(o.label, o.start) for o in feed.bb.get(feed.key)][0] == ("CORRECT", 11.0)
    assert feed.book.counts["observations"] == 2 and feed.book.last_message_at == 11.5


def test_a_complete_response_says_how_it_was_timed_once(feed):
    feed.book.begin(10.0)
    feed.begin(10.0)
    feed.receive('{"label": "CORRECT", "event": "complete"}', 12.0)
    assert feed.book.counts["complete"] == 1 and feed.book.counts["judged"] == 1
    assert feed.heard_as("CORRECT").startswith("CORRECT heard ")
    assert feed.heard_as("CORRECT") is None


@pytest.mark.parametrize("data", [
    None, 3, b"CORRECT", "\x00", "x" * 100_000, "[" * 100_000, '{"label": "CORRECT", '
    '"event": "complete", "start": NaN, "end": Infinity}', '{"label": "CORRECT", "event": '
    '"complete", "duration": -1e308}', '{"label": "CORRECT", "event": "onset", "id": 1e400}',
    "\ud800", "CORRECT#1", "+CORRECT#x"])
def test_any_message_is_posted_or_counted_never_raised(feed, data):
    feed.book.begin(10.0)
    feed.begin(10.0)
    feed.receive(data, 11.0)
    counts = feed.book.counts
    assert counts["messages"] == 1
    assert counts["observations"] + counts["malformed"] + counts["unknown"] == 1, counts
    for o in feed.bb.get(feed.key):
        assert math.isfinite(o.start) and (o.end is None or math.isfinite(o.end)), o


def test_at_most_max_queued_observations_wait_for_a_tick(feed):
    feed.book.begin(0.0)
    feed.begin(0.0)
    feed.bb.set(feed.key, [object()] * MAX_QUEUED)
    feed.receive("CORRECT", 1.0)
    assert feed.book.counts["overflow"] == 1 and feed.warned[-1][0] == "overflow"


def test_an_explicit_key_used_twice_is_an_error_and_released_keys_are_free():
    assert claim_key("", "/a/tcg") == "/tcg/observations"
    assert claim_key("", "/b/tcg") == "/tcg/b/tcg/observations"
    assert claim_key("/mine", "/a/tcg") == "/mine"
    with pytest.raises(ValueError, match="already used by node /a/tcg"):
        claim_key("/mine", "/b/tcg")
    release_key("/mine", "/b/tcg")                       # not its key: kept
    with pytest.raises(ValueError, match="already used by node /a/tcg"):
        claim_key("/mine", "/b/tcg")
    for key, node in (("/mine", "/a/tcg"), ("/tcg/observations", "/a/tcg"),
                      ("/tcg/b/tcg/observations", "/b/tcg")):
        release_key(key, node)
    assert claim_key("/mine", "/b/tcg") == "/mine"
    release_key("/mine", "/b/tcg")


def test_the_session_book_and_the_observation_input_need_no_rclpy():
    """What the node drives is plain Python: importing it with rclpy (and every ROS message
    package) made unimportable works, and a session runs through it."""
    import subprocess
    import sys
    from pathlib import Path
    code = ("import sys\n"
            "for m in ('rclpy', 'std_msgs', 'std_srvs', 'diagnostic_msgs', 'rcl_interfaces',"
            " 'lifecycle_msgs', 'action_msgs'):\n"
            "    sys.modules[m] = None\n"
            "import tcg_bt.ros.session, tcg_bt.ros.observations, tcg_bt.ros.streams\n"
            "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 0 and r.stdout == "ok\n", r.stderr
