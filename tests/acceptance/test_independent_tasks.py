"""The independent oracle (`tests/acceptance/independent_tasks.py`): tasks a user would teach,
written apart from `sim_humans.random_tasks`, learned from text files and replayed. A fixed
seed set (six of each of the eight task kinds). Each rate is a floor of what the learner
reaches today, per class of rule (`Task.reach`): a change that loses sessions fails here."""
import pytest

from tests.acceptance import independent_tasks as it

SEEDS = range(48)
SIZES = [5, 10, None]


@pytest.fixture(scope="module")
def judged():
    return {seed: it.judge(seed, SIZES) for seed in SEEDS}


def _rate(judged, size, reach):
    learnable = reproduced = 0
    for outcomes in judged.values():
        o = outcomes[SIZES.index(size)]
        if o.reach == reach:
            learnable += o.learnable
            reproduced += o.reproduced
    return learnable, reproduced


def test_every_file_says_what_the_rule_read(judged):
    for outcomes in judged.values():
        assert outcomes[0].problems == []


def test_the_perception_model_changes_no_clean_session(judged):
    assert [o.perception_differs for outcomes in judged.values() for o in outcomes
            if o.perception_differs] == []


def test_each_kind_of_task_is_drawn(judged):
    kinds = {o[-1].task.rstrip("0123456789") for o in judged.values()}
    assert kinds == {"quiz", "handover", "coach", "menu", "story", "metronome", "replycount",
                     "cleaner"}
    assert {o[-1].reach for o in judged.values()} == set(it.REACH)


@pytest.mark.parametrize("size,floor", [(5, 0.99), (10, 0.985), (None, 0.995)])
def test_rules_the_context_holds_are_learned(judged, size, floor):
    learnable, reproduced = _rate(judged, size, "holds")
    assert learnable > 300 and reproduced / learnable >= floor, (reproduced, learnable)


@pytest.mark.parametrize("size,floor,reach", [
    (10, 0.55, "counts one action"), (None, 0.68, "counts one action"),
    (10, 0.6, "counts replies"), (None, 0.72, "counts replies")])
def test_rules_beyond_the_context_are_measured_apart(judged, size, floor, reach):
    # K counts a role group's actions, never one action among them nor responses: "the
    # fourth chunk of the story, whatever questions came between" and "the third raise ends
    # the set" are learned only where they coincide with the group's count or the previous
    # step (a known limit: these floors say where it stands)
    learnable, reproduced = _rate(judged, size, reach)
    assert learnable > 100 and reproduced / learnable >= floor, (reproduced, learnable)


@pytest.mark.xfail(strict=True, reason=(
    "a node that acts during responses (the teacher acted once the response was judged, "
    "before it ended) decides only when its silence window ends (tcg_bt/policy/session.py, "
    "deadline: only a node that waits reads its trigger): the take that overlapped HOLD's "
    "start in the recording has ended by then, its relation to HOLD is b instead of o, and "
    "the robot retracts. Every failure of rules the context holds comes from it."))
def test_a_node_that_acts_during_responses_decides_on_the_response():
    from tcg_bt.policy import PolicySelector
    from tcg_bt.replay import replay_one
    import tempfile
    import warnings
    import tcg_bt
    task = it.draw(41)
    train, held = it.pools(task, 41, 80, 30)
    with tempfile.TemporaryDirectory() as tmp:
        train_demos = it.write_read(task, train[:10], tmp + "/train")
        held_demo = it.write_read(task, [held[19]], tmp + "/held")[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = tcg_bt.learn(train_demos, task.transitions)
    assert not model.nodes["OFFER"].waits
    sel = PolicySelector(model)
    r = replay_one(model, held_demo, selector=sel)
    take = held_demo.transitions[0]
    assert sel.decisions[1].time < take.end       # HOLD begins while the take goes on
    assert r.produced == ["OFFER", "HOLD", "RELEASE"]
