"""Inference with back-off and generalisation (`tcg_bt.policy.predict`): learning a task from a
handful of demonstrations (issue 10), one test per cause.

Each builds the situation a new user meets in the first hour: few demonstrations from a
human who varies, held-out sessions that are learnable (every step they take occurs in
training after that action or after a member of its role group), and checks that the
model reproduces them.
"""
import pytest

from sim_humans.operator import generate
from tcg_bt import learn
from tcg_bt.context import END, TIMEOUT
from tcg_bt.demonstrations import Action as A
from tcg_bt.demonstrations import Demonstration as D
from tcg_bt.policy import predict
from tcg_bt.replay import replay_one
from tests.sessions import draw

def _ctx(L, T, R="none", K=1, H="START"):
    return {"L": L, "T": T, "R": R, "K": str(K), "H": H}


def test_backoff_only_offers_what_the_graph_allows_after_the_trigger(naming_sets):
    """Cause 1: at every back-off level the candidates are the destinations the graph has
    for the observed trigger (a reminder right after the person began answering is not)."""
    train, _ = naming_sets
    for seed in range(20):
        m = learn(draw(train, 5, 5000 + seed), ["CORRECT", "INCORRECT"])
        for label in m.nodes:
            for trig in sorted(m.triggers.get(label, set()) | {TIMEOUT}):
                for k in range(1, 8):
                    for rel in ("b", "d", "oi", "bi", "none"):
                        d = predict(m, _ctx(label, trig, rel, k, "PROMPT/INCORRECT"))
                        if d is None:
                            continue
                        assert d.label in m.allowed(label, trig), (seed, label, trig, k, rel, d.explain())


def _rename(demo, old, new):
    return D(demo.name, [a._replace(label=new if a.label == old else a.label) for a in demo.actions],
             demo.source)


@pytest.mark.parametrize("old,new", [("PROMPT", "AAA_prompt"), ("PROMPT", "zz"), ("REWARD", "A"),
                                     ("INCORRECT", "AAA"), ("CORRECT", "zzz_correct")])
def test_renaming_a_label_changes_no_decision(naming_sets, old, new):
    """Cause 2: behaviour must not depend on spelling; ties go by evidence, never by name."""
    train, held = naming_sets
    trans = ["CORRECT", "INCORRECT"]
    trans_new = [new if t == old else t for t in trans]
    for seed in range(10):
        drawn = draw(train, 3, 7000 + seed)
        m1 = learn(drawn, trans)
        m2 = learn([_rename(d, old, new) for d in drawn], trans_new)
        back = {new: old}
        for d in held:
            r1 = replay_one(m1, d)
            r2 = replay_one(m2, _rename(d, old, new))
            assert [back.get(x, x) for x in r2.produced] == r1.produced, (seed, d.name)
            assert r1.outcome == r2.outcome


def test_the_kth_placement_ends_the_session_whatever_placement_it_was():
    """Cause 3: when training only ever ended after P_BOX or P_SQA, the sixth placement
    still ends the session when it is a P_DQA (the placements share their endings)."""
    demos = generate("packaging", 60, 3)
    train = [d for d in demos if d.robot_actions[-1].label != "P_DQA"][:8]
    held = [d for d in demos if d.robot_actions[-1].label == "P_DQA"]
    assert train and held
    m = learn(train, ["INS"])
    assert "L" not in m.group_of("P_DQA").features
    assert END in m.allowed("P_DQA", TIMEOUT)
    results = [replay_one(m, d) for d in held]
    assert all(r.produced[-1] == "P_DQA" and r.outcome == "success" for r in results)
    assert sum(r.match for r in results) == len(results)


def test_occurrence_index_above_the_largest_seen_reads_as_the_largest():
    """Cause 4: a third reminder when training had a first and a second counts as 'at least
    the second', not as an unseen context."""
    m = learn(generate("object_naming", 123, 1), ["CORRECT", "INCORRECT"])
    seen = max(int(k) for k in m.group_of("PROMPT").factors["K"])
    d_max = predict(m, _ctx("PROMPT", "INCORRECT", "b", seen))
    d_above = predict(m, _ctx("PROMPT", "INCORRECT", "b", seen + 3))
    assert d_above.action == d_max.action and d_above.backoff == 0
    assert f"K={seen + 3} unseen, read as {seen}" in d_above.reason
    # the factoring of K merges only neighbouring values: every factor is a range
    kmap = m.group_of("PROMPT").factors["K"]
    ids = [kmap[k] for k in sorted(kmap, key=int)]
    assert all(ids.index(x) + ids.count(x) - 1 == len(ids) - 1 - ids[::-1].index(x) for x in ids)


def _speech(answer_start, answer_end, nxt):
    """A robot utterance SAY (0-2 s), an answer, then the teacher's next action."""
    return [A("SAY", 0.0, 2.0), A("ANS", answer_start, answer_end, True), A(nxt, 4.0, 5.0)]


def test_relation_generalises_by_the_end_point_that_decides():
    """Cause 5: an answer that began while the robot was speaking and ended after it (oi)
    is the same case as one that began and ended while it spoke (d): what decides is that
    it began before the robot's action ended."""
    demos = [D(f"d{i}", _speech(0.5 + 0.1 * i, 1.5, "WAIT")) for i in range(3)] + \
            [D(f"a{i}", _speech(2.5 + 0.1 * i, 3.0, "NEXT")) for i in range(3)]
    m = learn(demos, ["ANS"])
    g = m.group_of("SAY")
    assert "R" in g.features and g.comparisons == ("se",)
    d = predict(m, _ctx("SAY", "ANS", "oi"))
    assert d.action == "WAIT" and "relation oi unseen, as d by its end points (se)" in d.reason
    assert predict(m, _ctx("SAY", "ANS", "mi")).action == "NEXT"
    assert "R decided by se (response start vs action end)" in m.describe()
