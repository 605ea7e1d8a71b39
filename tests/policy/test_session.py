import math
import random

import pytest

from sim_humans.inspector import Inspector
from sim_humans.operator import TRANSITIONS, demonstrate, generate, generate_heldout
from sim_humans.participant import Participant
from tcg_bt import Observation, PolicySelector, learn
from tcg_bt.replay import replay, replay_one


def scripted(task, script, seed=0, **kw):
    human = Participant.scripted(script) if task == "object_naming" else Inspector.scripted(script)
    return demonstrate(task, random.Random(seed), human, **kw)


def labels(model, demo):
    r = replay_one(model, demo)
    assert r.match, r.reason
    return r.produced


def test_correct_after_command_is_rewarded(naming):
    assert labels(naming, scripted("object_naming", "correct")) == ["COMMAND", "REWARD"]


def test_never_correct_gives_four_prompts_then_abort(naming):
    demo = scripted("object_naming", "incorrect, silent, incorrect, silent, silent")
    assert labels(naming, demo) == ["COMMAND"] + ["PROMPT"] * 4 + ["ABORT"]


def test_overlapping_and_during_responses(naming):
    demo = scripted("object_naming", "incorrect@during, silent, correct@overlap")
    assert labels(naming, demo) == ["COMMAND", "PROMPT", "PROMPT", "REWARD"]


def test_three_prompt_protocol_is_learned_as_three():
    m = learn(generate("object_naming", 123, seed=2, max_prompts=3), TRANSITIONS["object_naming"])
    demo = scripted("object_naming", "silent, silent, silent, silent", max_prompts=3)
    assert labels(m, demo) == ["COMMAND"] + ["PROMPT"] * 3 + ["ABORT"]


def test_held_out_mixes_are_all_reproduced(naming, packaging):
    train_n = generate("object_naming", 123, seed=1)
    held = generate_heldout("object_naming", 30, seed=5, train_demos=train_n)
    rep = replay(naming, held)
    assert rep.reproduced == len(held), [r.reason for r in rep.results if not r.match]
    train_p = generate("packaging", 30, seed=1)
    held = generate_heldout("packaging", 20, seed=5, train_demos=train_p)
    rep = replay(packaging, held)
    assert rep.reproduced == len(held), [r.reason for r in rep.results if not r.match]


def test_placement_follows_the_inspection_relation(packaging):
    # first inspection 2.5 s (ends during the next PICK) -> P_SQA; the second one is long
    # (still running at the end of the PICK) -> P_BOX; then it ends before the next PICK -> P_DQA
    demo = scripted("packaging", [(0.2, 2.5), (0.2, 7.0), (0.2, 2.0)])
    produced = labels(packaging, demo)
    assert produced[:6] == ["PICK", "P_DQA", "PICK", "P_SQA", "PICK", "P_BOX"]
    assert produced.count("PICK") == 6 and len(produced) == 12


def test_decisions_are_explained_with_order(naming):
    r = replay_one(naming, scripted("object_naming", "incorrect, correct"))
    assert r.orders and all(o >= 1 for o in r.orders)
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    d = sel.step(100.0)
    text = d.explain()
    assert "after COMMAND: PROMPT" in text and "order" in text and "T=TIMEOUT" in text


def test_unknown_label_and_garbage_are_discarded_and_counted(naming):
    sel = PolicySelector(naming)
    sel.start(0.0)
    assert sel.observe(Observation("SNEEZE", 1.0, 1.2)) is False
    assert sel.observe(Observation("CORRECT", math.nan)) is False
    assert sel.observe(object()) is False
    assert sel.observe(Observation("CORRECT", 5.0, 1.0)) is False   # ends before it starts
    assert sel.counts["unknown"] == 1 and sel.counts["malformed"] == 3
    assert sel.counts["discarded"] == 4


def test_observation_that_never_ends_does_not_hang(naming):
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.observe(Observation("INCORRECT", 1.0))        # onset, never an offset
    sel.action_ended("COMMAND", 2.5)
    assert sel.step(5.0) is None                      # waits for the response to end ...
    deadline = sel.deadline
    assert deadline < 2.5 + naming.nodes["COMMAND"].timeout + naming.max_wait + 1e-9
    d = sel.step(deadline)                            # ... but not for ever
    assert d is not None and d.action == "PROMPT"


def unanswerable(model):
    """The same model with every n-gram table emptied: no decision can be inferred."""
    import copy
    broken = copy.deepcopy(model)
    for g in broken.groups:
        for t in g.tables:
            t.counts = {}
    return broken


def test_fallback_fires_once(naming):
    sel = PolicySelector(naming, fallback="ABORT")
    sel.start(0.0)
    sel.model = unanswerable(naming)
    sel.action_ended("COMMAND", 2.0)
    d = sel.step(50.0)
    assert d.fallback and d.action == "ABORT" and "fallback ABORT" in d.reason
    sel.action_ended("ABORT", 52.0)
    d = sel.step(80.0)
    assert d.action is None and sel.outcome == "failed"
    assert sum(x.fallback and x.action is not None for x in sel.decisions) == 1


def test_no_fallback_ends_session_failed(naming):
    sel = PolicySelector(naming, fallback=None)
    sel.start(0.0)
    sel.model = unanswerable(naming)
    sel.action_ended("COMMAND", 2.0)
    d = sel.step(50.0)
    assert d.action is None and sel.outcome == "failed"


def test_transition_unseen_in_training_is_discarded():
    demos = generate("object_naming", 40, seed=3)
    m = learn(demos, TRANSITIONS["object_naming"])
    sel = PolicySelector(m)
    sel.start(0.0)
    assert sel.observe(Observation("LAUGH", 0.5, 0.9)) is False
    sel.action_ended("COMMAND", 2.5)
    assert sel.step(100.0).action == "PROMPT"


def test_confidence_below_threshold_is_ignored(naming):
    sel = PolicySelector(naming, min_confidence=0.6)
    sel.start(0.0)
    assert sel.observe(Observation("CORRECT", 1.0, 1.5, confidence=0.3)) is False
    assert sel.counts["low_confidence"] == 1
    sel.action_ended("COMMAND", 2.5)
    assert sel.step(100.0).action == "PROMPT"          # the weak CORRECT was not heard
    sel.action_ended("PROMPT", 103.0)
    assert sel.observe(Observation("CORRECT", 103.5, 104.0, confidence=0.9)) is True
    d = sel.step(200.0)
    assert d.action == "REWARD"


def test_offset_completes_the_onset(naming):
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.observe(Observation("CORRECT", 2.0))
    sel.observe(Observation("CORRECT", 2.0, 2.8))
    assert len(sel.observations) == 1 and sel.observations[0].end == 2.8
    sel.observe(Observation("CORRECT", 2.0, 2.8))       # a repeated report is a duplicate
    assert sel.counts["duplicates"] == 1


def test_fallback_and_cut_decisions_carry_the_context_they_were_taken_in(naming):
    """The context dict of a decision nothing was inferred for, or that cut the session, is
    the context of `tcg_bt.context.context` (features in their order), as is a predicted one's."""
    from tcg_bt.context import FEATURES, Span, context
    sel = PolicySelector(naming, fallback="ABORT")
    sel.start(0.0)
    sel.model = unanswerable(naming)
    sel.action_ended("COMMAND", 2.0)
    d = sel.step(50.0)
    want = context(Span("COMMAND", 0.0, 2.0), 1, "START", [], 50.0, naming.tolerance, naming.relations)
    assert d.fallback and list(d.context) == list(FEATURES) and d.context == want

    sel = PolicySelector(naming)
    sel.max_actions = 1
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.0)
    d = sel.step(50.0)
    want = context(Span("COMMAND", 0.0, 2.0), 1, "START", [], 50.0, naming.tolerance, naming.relations)
    assert d.action is None and d.reason == "more than 1 actions: session cut"
    assert list(d.context) == list(FEATURES) and d.context == want and sel.outcome == "failed"
    # a predicted decision is a fresh copy: changing it changes no later decision
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.0)
    first = sel.step(50.0)
    first.context["T"], first.candidates["X"] = "changed", 1.0
    again = PolicySelector(naming)
    again.start(0.0)
    again.action_ended("COMMAND", 2.0)
    second = again.step(50.0)
    assert second.context["T"] != "changed" and "X" not in second.candidates


def _handover(n=4):
    """A teacher who acts during responses: a take begun while the arm moves is judged once
    begun (HOLD 0.3 s after OFFER ends, the take still going on; then RELEASE after a
    silence), a take after it 0.5 s after its onset (RELEASE), silence: RETRACT."""
    from tcg_bt.demonstrations import Action as A, Demonstration as D
    out = []
    for k in range(n):
        j = 0.01 * k
        out += [D(f"across{k}", [A("OFFER", 0, 2), A("TAKE", 1.6 + j, 3.6, True),
                                 A("HOLD", 2.3 + j, 4), A("RELEASE", 6.5, 7.5)]),
                D(f"after{k}", [A("OFFER", 0, 2), A("TAKE", 2.6 + j, 3.8, True),
                                A("RELEASE", 3.1 + j, 4.1)]),
                D(f"silent{k}", [A("OFFER", 0, 2), A("RETRACT", 4.5 + j, 6)])]
    return learn(out, ["TAKE"], check=False)


def test_a_node_that_acts_during_responses_decides_after_the_onset():
    model = _handover()
    offer = model.nodes["OFFER"]
    assert not offer.waits and offer.decides == {"TAKE": pytest.approx(0.4 + 0.0075)}
    sel = PolicySelector(model, perception=False)
    sel.start(0.0)
    sel.observe(Observation("TAKE", 1.6))              # an onset: the take goes on
    sel.action_ended("OFFER", 2.0)
    assert sel.deadline == pytest.approx(2.4075)       # not at the window (2 + 2.5)
    d = sel.step(2.41)
    assert d.action == "HOLD" and d.context["R"] == "oi"
    sel.observe(Observation("TAKE", 1.6, 3.6))         # ends while HOLD goes on, as recorded
    sel.action_ended("HOLD", 4.0)
    d = sel.step(7.0)
    assert d.action == "RELEASE" and d.context["R"] == "o"


def test_a_node_without_decides_decides_at_its_window_as_older_models_do():
    import dataclasses
    model = _handover()
    model.nodes["OFFER"] = dataclasses.replace(model.nodes["OFFER"], decides={})
    sel = PolicySelector(model, perception=False)
    sel.start(0.0)
    sel.observe(Observation("TAKE", 1.6))
    sel.action_ended("OFFER", 2.0)
    assert sel.deadline == pytest.approx(2.0 + model.nodes["OFFER"].timeout)


def test_a_teacher_who_decided_at_the_window_whatever_the_response_keeps_it(packaging):
    # the packaging robot places an item when its PICK is done, whatever the inspection
    assert [n.decides for n in packaging.nodes.values() if not n.waits] == [{}, {}, {}]


def test_decides_are_reproduced_through_perception():
    model = _handover()
    from tcg_bt.demonstrations import Action as A, Demonstration as D
    demo = D("held", [A("OFFER", 0, 2), A("TAKE", 1.7, 3.9, True), A("HOLD", 2.4, 4),
                      A("RELEASE", 6.5, 7.5)])
    sel = PolicySelector(model)
    r = replay_one(model, demo, selector=sel)
    assert r.match, r.reason
    assert sel.decisions[1].time < 3.9                 # HOLD began while the take went on


def test_a_node_answered_by_two_kinds_of_response_listens_for_its_window():
    """The teacher heard every response begun in the window and decided on the latest: where
    a second kind of response may begin during the first, deciding on the first's onset
    would cut the second off (the generated tasks: RESET heard YES, then POINTS)."""
    from tcg_bt.demonstrations import Action as A, Demonstration as D
    out = []
    for k in range(4):
        j = 0.01 * k
        out += [D(f"take{k}", [A("OFFER", 0, 2), A("TAKE", 1.6 + j, 3.6, True),
                               A("HOLD", 2.3 + j, 4), A("RELEASE", 6.5, 7.5)]),
                D(f"stop{k}", [A("OFFER", 0, 2), A("STOP", 1.6 + j, 3.6, True),
                               A("RETRACT", 2.3 + j, 4)]),
                D(f"silent{k}", [A("OFFER", 0, 2), A("RETRACT", 4.5 + j, 6)])]
    model = learn(out, ["TAKE", "STOP"], check=False)
    assert not model.nodes["OFFER"].waits and model.nodes["OFFER"].decides == {}


def test_a_response_decided_on_is_answered_through_perception():
    """After a node that decided on a take's onset, a take begun during HOLD (the person
    answering HOLD while the first take still goes on) is a response to HOLD, as it is
    without the perception model: never merged into the first."""
    model = _handover()
    sels = []
    for perception in (True, False):
        sel = PolicySelector(model, perception=perception)
        sel.start(0.0)
        sel.observe(Observation("TAKE", 1.6, None, None, "a"))
        sel.action_ended("OFFER", 2.0)
        assert sel.step(2.41).action == "HOLD"
        sel.observe(Observation("TAKE", 3.0, None, None, "b"))   # the first still goes on
        sel.observe(Observation("TAKE", 1.6, 3.6, None, "a"))
        sel.observe(Observation("TAKE", 3.0, 3.9, None, "b"))
        sels.append([(o.start, o.end) for o in sel.observations])
    assert sels[0] == sels[1] == [(1.6, 3.6), (3.0, 3.9)]
