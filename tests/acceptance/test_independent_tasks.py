"""The independent oracle (`tests/acceptance/independent_tasks.py`): tasks a user would teach,
written apart from `sim_humans.random_tasks`, learned from text files and replayed. A fixed
seed set (six of each of the seven task kinds); the rates are floors of what the learner
reaches today, so a change that loses sessions fails here."""
import pytest

from tests.acceptance import independent_tasks as it

SEEDS = range(42)
SIZES = [5, 10, None]
# tasks whose every rule the TCG's context (L, T, R, K, H) can hold
EXPRESSIBLE = ("quiz", "handover", "menu", "metronome")


@pytest.fixture(scope="module")
def judged():
    return {seed: it.judge(seed, SIZES) for seed in SEEDS}


def _rate(judged, size, kinds=None, counts_replies=False):
    learnable = reproduced = 0
    for outcomes in judged.values():
        o = outcomes[SIZES.index(size)]
        if o.counts_replies != counts_replies:
            continue
        if kinds is not None and o.task.rstrip("0123456789") not in kinds:
            continue
        learnable += o.learnable
        reproduced += o.reproduced
    return learnable, reproduced


def test_every_file_says_what_the_rule_read(judged):
    for outcomes in judged.values():
        assert outcomes[0].problems == []


def test_the_perception_model_changes_no_clean_session(judged):
    assert [o.perception_differs for outcomes in judged.values() for o in outcomes
            if o.perception_differs] == []


def test_each_kind_of_task_is_drawn_and_teaches_learnable_sessions(judged):
    kinds = {o[-1].task.rstrip("0123456789") for o in judged.values()}
    assert kinds == {"quiz", "handover", "coach", "menu", "story", "metronome", "replycount"}
    assert _rate(judged, None)[0] > 1000


@pytest.mark.parametrize("size,floor", [(5, 0.91), (10, 0.89), (None, 0.94)])
def test_learnable_sessions_are_reproduced(judged, size, floor):
    learnable, reproduced = _rate(judged, size)
    assert learnable > 500 and reproduced / learnable >= floor, (reproduced, learnable)


@pytest.mark.parametrize("size", [10, None])
def test_tasks_the_context_can_hold_are_learned(judged, size):
    learnable, reproduced = _rate(judged, size, EXPRESSIBLE)
    assert learnable > 400 and reproduced / learnable >= 0.99, (reproduced, learnable)


def test_a_rule_that_counts_replies_is_reported_apart(judged):
    # the TCG counts robot actions (K), never responses: "the third raise ends the set" is
    # learned only where it coincides with a count of actions or the previous step (a known
    # limit, measured apart from the rates above)
    learnable, reproduced = _rate(judged, None, counts_replies=True)
    assert learnable > 100 and reproduced / learnable >= 0.65, (reproduced, learnable)
