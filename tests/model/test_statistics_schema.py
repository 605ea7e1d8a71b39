"""The kept statistics block's validator (`tcg_bt.model.statistics_schema`): each check names
the field and says what is wrong (the malformed corpus, tests/acceptance/, has many more)."""
import copy

import pytest

from tcg_bt import ModelError, learn
from tcg_bt.model.statistics_schema import check_statistics
from tests.toy import fig2_demos


@pytest.fixture(scope="module")
def block():
    """Fig. 2's statistics: A (4 occurrences, all triggered by x), B and C (terminal)."""
    return learn(fig2_demos(), ["x"], check=False, keep_statistics=True).statistics


def test_a_learned_models_block_passes(block):
    check_statistics(copy.deepcopy(block))


def _set(path, value):
    def edit(d):
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
    return edit


EDITS = [
    ("head: a reserved transition", _set(["transitions"], ["x", "TIMEOUT"]),
     "statistics.transitions", "'TIMEOUT' is reserved (the trigger of a timeout)"),
    ("node: late responses to a node never triggered", _set(["nodes", "B", "late"], 1),
     "statistics.nodes.B.late", "must be at most 0 (triggered), got 1"),
    ("node: onset of a node never triggered", _set(["nodes", "B", "onset"], 1.0),
     "statistics.nodes.B.onset", "must be null exactly when the node was never triggered"),
    ("edges: a timeout edge counted as triggered", _set(["edges", 3, 2], "x"),
     "statistics.nodes.B.timeout", "counts disagree: the timeout edges from B count 0, the "
                                   "node's timeouts 1"),
    ("step: triggered without a relation", _set(["sequences", 0, 1, 0, 2], "none"),
     "statistics.sequences[0][1][0]", "a step triggered by x needs a relation, got 'none'"),
    ("step: a next action that is not the following step", _set(["sequences", 0, 1, 0, 3], "B"),
     "statistics.sequences[0][1][0]", "next action 'B', expected 'A' (the following step)"),
    ("sequences: a step the edges do not count", _set(["sequences", 0, 1, 1, 1], "TIMEOUT"),
     "statistics.edges", "counts disagree: the sequences step A -> C on TIMEOUT 1 times, the "
                         "edges 0"),
    ("perception: shortest durations out of order",
     _set(["perception", "labels", "x", "lowest"], [0.5, 1, 0.5, 1.5]),
     "statistics.perception.labels.x.lowest", "the shortest durations must be in increasing order"),
    ("histogram: a bin twice", _set(["perception", "labels", "x", "hist"], [[65, 2], [65, 1], [76, 1]]),
     "statistics.perception.labels.x.hist[1]", "bin 65 is listed twice"),
    ("options: an unknown feature", _set(["options", "features"], ["L", "Q"]),
     "statistics.options.features", "expected a list of context features (L, T, R, K, H)"),
]


@pytest.mark.parametrize("what, edit, field, message", EDITS, ids=[e[0] for e in EDITS])
def test_each_check_names_the_field_and_the_problem(block, what, edit, field, message):
    d = copy.deepcopy(block)
    edit(d)
    with pytest.raises(ModelError) as err:
        check_statistics(d)
    assert err.value.field == field and message in err.value.reason, (what, str(err.value))
