"""Decisions recorded through perception (`tcg_bt.learning.turns`): each turn keeps every
detection that could have triggered it, merged as the run-time filter merges pieces, and
`derive` gives back the recorded steps when nothing is dropped."""
import pytest

from sim_humans import generate
from sim_humans.operator import TRANSITIONS
from tcg_bt.demonstrations import Action as A
from tcg_bt.demonstrations import Demonstration as D
from tcg_bt.errors import ModelError
from tcg_bt.learning.statistics import count
from tcg_bt.learning.turns import derive, read_turns, turns_of


def _split(demo):
    return ([a for a in demo.actions if not a.transition], [a for a in demo.actions if a.transition])


@pytest.mark.parametrize("task", ["object_naming", "packaging", "handover"])
def test_derive_keeping_every_detection_gives_the_recorded_steps(task):
    demos = generate(task, 30, seed=2)
    stats = count(demos, TRANSITIONS[task], 0.05, perceived=True)
    again = {}
    for seq, n in stats.turns.items():
        key = derive(seq, lambda c: True)
        again[key] = again.get(key, 0) + n
    assert again == dict(stats.sequences)


def test_pieces_closer_than_the_dropout_are_one_detection_but_never_across_an_action():
    demo = D("d", [A("ASK", 0, 2), A("x", 2.5, 3.0, True), A("x", 3.2, 3.6, True),
                   A("ASK", 5, 6), A("x", 6.1, 6.5, True), A("DONE", 8, 9)])
    robot, obs = _split(demo)
    merged = turns_of(robot, obs, 0.05, False, dropout=0.5)
    apart = turns_of(robot, obs, 0.05, False, dropout=0.1)
    assert [len(t[3]) for t in merged] == [1, 1, 0]        # 2.5-3.6 one piece; 6.1-6.5 its own
    assert [len(t[3]) for t in apart] == [2, 1, 0]
    assert [(t[0], t[1]) for t in merged] == [("ASK", "ASK"), ("ASK", "DONE"), ("DONE", "END")]
    # the merged detection, begun before the second ASK, is that turn's `pre` (before it)
    assert merged[0][2] is None and merged[1][2][:3] == ("x", "b", merged[0][3][0][2])


def test_dropping_every_detection_leaves_timeouts_without_a_relation():
    demo = D("d", [A("ASK", 0, 2), A("x", 2.5, 3.0, True), A("DONE", 4, 5)])
    robot, obs = _split(demo)
    assert derive(turns_of(robot, obs, 0.05, False, 0.5), lambda c: False) == (
        ("ASK", "TIMEOUT", "none", "DONE"), ("DONE", "TIMEOUT", "none", "END"))


@pytest.mark.parametrize("edit, field, message", [
    (lambda t: t[0].__setitem__(0, 0), "statistics.turns[0]", "expected [count >= 1, [turn, ...]]"),
    (lambda t: t[0][1][0].__setitem__(0, "NOPE"), "statistics.turns[0]", "unknown action 'NOPE'"),
    (lambda t: t[0][1][0][3].append(["y", "b", 1, False]), "statistics.turns[0]",
     "malformed detection ['y', 'b', '1', 'False']"),
    (lambda t: t.pop(), "statistics.turns", "counts disagree: the turns count"),
])
def test_a_malformed_turns_block_names_its_field(edit, field, message):
    demos = generate("packaging", 10, seed=3)
    stats = count(demos, TRANSITIONS["packaging"], 0.05, perceived=True)
    kept = stats.to_dict()["turns"]
    edit(kept)
    with pytest.raises(ModelError) as err:
        read_turns(kept, stats, "statistics.turns")
    assert err.value.field == field and message in err.value.reason
