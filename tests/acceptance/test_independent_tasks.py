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


@pytest.mark.parametrize("size,floor", [(5, 0.79), (10, 0.81), (None, 0.88)])
def test_a_count_of_one_action_among_alternatives_is_learned_mostly(judged, size, floor):
    # a role group whose members are better counted apart is split (the cleaner: "the sixth
    # wipe, however often the robot paused"); a count of one action read after another ("after
    # the answer, if that was the last chunk") is still beyond the context
    learnable, reproduced = _rate(judged, size, "counts one action")
    assert learnable > 200 and reproduced / learnable >= floor, (reproduced, learnable)


@pytest.mark.parametrize("size,floor", [(10, 0.6), (None, 0.75)])
def test_a_count_of_responses_is_measured_apart(judged, size, floor):
    # K counts robot actions, never responses: "the third raise ends the set" is learned only
    # where it coincides with a count of actions or the previous step (a known limit)
    learnable, reproduced = _rate(judged, size, "counts replies")
    assert learnable > 100 and reproduced / learnable >= floor, (reproduced, learnable)


def test_the_nth_of_one_action_is_counted_apart_from_its_alternatives():
    """The cleaner wipes `wipes` times, pausing while the person works: WIPE, PAUSE and DONE
    follow a WIPE, so they were one role group and K counted pauses as wipes; counted
    apart, every held-out session is reproduced from all demonstrations."""
    [outcome] = it.judge(15, [None])
    assert outcome.task == "cleaner15" and outcome.learnable == outcome.reproduced == 30


def test_a_node_that_acts_during_responses_decides_on_the_response():
    """The teacher judged the take once it had begun and moved on while it went on: the
    robot decides the learned wait after its onset (`Node.decides`), with the take still
    going on, so HOLD overlaps it as in the recording (`o`, not `b`) and the robot releases."""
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
