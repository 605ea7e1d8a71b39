"""The kept statistics block's validator (`tcg_bt.model.statistics_schema`): each check names
the field and says what is wrong (the malformed corpus, tests/acceptance/, has many more)."""
import copy

import pytest

from tcg_bt import ModelError, learn
from tcg_bt.model.statistics_schema import check_statistics
from tests.toy import fig2_demos
from tests.tree_edits import refusal, set_at


@pytest.fixture(scope="module")
def block():
    """Fig. 2's statistics: A (4 occurrences, all triggered by x), B and C (terminal)."""
    return learn(fig2_demos(), ["x"], check=False, keep_statistics=True).statistics


def test_a_learned_models_block_passes(block):
    check_statistics(copy.deepcopy(block))


EDITS = [
    ("head: a reserved transition", set_at(["transitions"], ["x", "TIMEOUT"]),
     "statistics.transitions", "'TIMEOUT' is reserved (the trigger of a timeout)"),
    ("node: late responses to a node never triggered", set_at(["nodes", "B", "late"], 1),
     "statistics.nodes.B.late", "must be at most 0 (triggered), got 1"),
    ("node: onset of a node never triggered", set_at(["nodes", "B", "onset"], 1.0),
     "statistics.nodes.B.onset", "must be null exactly when the node was never triggered"),
    ("node: decided waits of an unknown label", set_at(["nodes", "A", "decided", "y"], ["1/1", 1]),
     "statistics.nodes.A.decided", "'y' is not a transition"),
    ("node: decided waits that do not count the triggered steps",
     set_at(["nodes", "A", "decided", "x"], ["1/1", 3]),
     "statistics.nodes.A.decided", "counts disagree: 3 waits, expected 4 (triggered)"),
    ("edges: a timeout edge counted as triggered", set_at(["edges", 3, 2], "x"),
     "statistics.nodes.B.timeout", "counts disagree: the timeout edges from B count 0, the "
                                   "node's timeouts 1"),
    ("step: triggered without a relation", set_at(["sequences", 0, 1, 0, 2], "none"),
     "statistics.sequences[0][1][0]", "a step triggered by x needs a relation, got 'none'"),
    ("step: a next action that is not the following step", set_at(["sequences", 0, 1, 0, 3], "B"),
     "statistics.sequences[0][1][0]", "next action 'B', expected 'A' (the following step)"),
    ("sequences: a step the edges do not count", set_at(["sequences", 0, 1, 1, 1], "TIMEOUT"),
     "statistics.edges", "counts disagree: the sequences step A -> C on TIMEOUT 1 times, the "
                         "edges 0"),
    ("perception: shortest durations out of order",
     set_at(["perception", "labels", "x", "lowest"], [0.5, 1, 0.5, 1.5]),
     "statistics.perception.labels.x.lowest", "the shortest durations must be in increasing order"),
    ("histogram: a bin twice", set_at(["perception", "labels", "x", "hist"], [[65, 2], [65, 1], [76, 1]]),
     "statistics.perception.labels.x.hist[1]", "bin 65 is listed twice"),
    ("options: an unknown feature", set_at(["options", "features"], ["L", "Q"]),
     "statistics.options.features", "expected a list of context features (L, T, R, K, H)"),
]


@pytest.mark.parametrize("what, edit, field, message", EDITS, ids=[e[0] for e in EDITS])
def test_each_check_names_the_field_and_the_problem(block, what, edit, field, message):
    err = refusal(check_statistics, block, edit, ModelError)
    assert err.field == field and message in err.reason, (what, str(err))
