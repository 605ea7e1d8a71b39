"""The message forms of the action topics (no ROS needed)."""
import pytest

from tcg_bt.ros.levels import Event, LevelTracker, Malformed, parse


@pytest.mark.parametrize("data, event", [
    ("CORRECT", Event("level", "CORRECT")),
    ("  INS \n", Event("level", "INS")),
    ("", Event("level", "")),
    ("   ", Event("level", "")),
    ("+CORRECT", Event("onset", "CORRECT")),
    ("-CORRECT", Event("offset", "CORRECT")),
    ('{"label": "INS", "event": "onset"}', Event("onset", "INS")),
    ('{"label": "INS", "event": "offset", "confidence": 0.5}', Event("offset", "INS", 0.5)),
    ('{"label": "P_DQA", "event": "onset", "confidence": 1}', Event("onset", "P_DQA", 1.0)),
])
def test_forms(data, event):
    assert parse(data) == event


@pytest.mark.parametrize("data", [
    "{not json", "[1, 2]", '{"label": 3, "event": "onset"}', '{"label": "X"}',
    '{"label": "X", "event": "start"}', '{"label": "X", "event": "onset", "confidence": 2}',
    '{"label": "X", "event": "onset", "confidence": true}', '{"label": "X", "event": "onset", "t": 1}',
    "+", "-", "two words", "bad\x00label", "ü", "X" * 5000, None, 3,
])
def test_malformed(data):
    with pytest.raises(Malformed):
        parse(data)


def test_level_style_intervals():
    tr = LevelTracker()
    assert tr.feed(parse("A"), 1.0) == [("onset", "A", 1.0)]
    assert tr.feed(parse("A"), 1.5) == []                       # a feed publishing at a rate
    assert tr.feed(parse("B"), 2.0) == [("offset", "A", 1.0, 2.0), ("onset", "B", 2.0)]
    assert tr.feed(parse(""), 3.0) == [("offset", "B", 2.0, 3.0)]
    assert tr.feed(parse(""), 4.0) == []


def test_explicit_events_overlap_and_bad_offset():
    tr = LevelTracker()
    assert tr.feed(parse("+A"), 1.0) == [("onset", "A", 1.0)]
    assert tr.feed(parse("+B"), 1.2) == [("onset", "B", 1.2)]
    assert tr.feed(parse("+A"), 1.3) == []
    assert tr.feed(parse("-A"), 2.0) == [("offset", "A", 1.0, 2.0)]
    with pytest.raises(Malformed):
        tr.feed(parse("-A"), 2.1)
    assert tr.close_all(3.0) == [("offset", "B", 1.2, 3.0)]
    assert tr.open == {}
