"""Helpers shared by the tests of learning, prediction and perception: the varied
object-naming population few-demonstration tests draw from, and a policy session driven by
hand to its next decision."""
import random

from tcg_bt import PolicySelector

# the object-naming operator of `naming_sets` (tests/conftest.py): a human who varies
VARIED_NAMING = dict(timing={"after": 0.4, "overlap": 0.3, "during": 0.3}, p_success=0.6,
                     after_delay=(0.1, 2.6), duration=(0.3, 2.0), react_gap=(0.5, 0.25),
                     window=3.0)


def draw(pool, n, seed):
    """`n` demonstrations of `pool`, drawn with `seed`."""
    return random.Random(seed).sample(pool, n)


def after_pick(model, perception=True, end=4.0):
    """A packaging session at the decision after its first PICK (0 .. end)."""
    sel = PolicySelector(model, perception=perception)
    assert sel.start(0.0).action == "PICK"
    sel.action_ended("PICK", end)
    return sel


def decide(sel, until=60.0):
    """Step `sel` from deadline to deadline up to `until`: the first decision taken."""
    while sel.deadline is not None and sel.deadline <= until:
        d = sel.step(sel.deadline)
        if d is not None:
            return d
    raise AssertionError("no decision")
