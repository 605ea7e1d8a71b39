"""The model file's validator (`tcg_bt.model.schema`): each check of a model's fields, names
and counts names the field and says what is wrong (the malformed corpus, tests/acceptance/,
has many more)."""
import copy

import pytest

from tcg_bt import ModelError, learn
from tcg_bt.model import to_dict
from tcg_bt.model.schema import check
from tests.toy import fig2_demos
from tests.tree_edits import refusal, set_at


@pytest.fixture(scope="module")
def model():
    """Fig. 2's model as plain data: nodes A, B, C in one group, four tables."""
    return to_dict(learn(fig2_demos(), ["x"], check=False))


def test_a_learned_model_passes(model):
    check(copy.deepcopy(model))


TABLE = ["groups", 0, "tables", 0]
EDITS = [
    # check_model: every field's type and range, part by part
    ("top: unknown relations", set_at(["relations"], "ring"),
     "relations", "unknown relations 'ring', expected one of allen, point"),
    ("summary: longest beyond MAX_ACTIONS", set_at(["summary", "longest"], 10**5),
     "summary.longest", "must be at most 10000, got 100000"),
    ("node: waits not a bool", set_at(["nodes", "A", "waits"], 1), "nodes.A.waits", "expected bool, got int"),
    ("node: decides of an unknown label", set_at(["nodes", "A", "decides"], {"y": 0.5}),
     "nodes.A.decides", "'y' is not a transition"),
    ("node: decides a negative wait", set_at(["nodes", "A", "decides"], {"x": -0.5}),
     "nodes.A.decides.x", "must be at least 0"),
    ("edge: an unknown trigger", set_at(["edges", 0, "trigger"], "y"),
     "edges[0].trigger", "trigger 'y' is neither a transition nor TIMEOUT"),
    ("group: factors of an unknown feature", set_at(["groups", 0, "factors", "Q"], {}),
     "groups[0].factors", "unknown context feature 'Q'"),
    ("table: a feature without factors", set_at([*TABLE, "features"], ["T"]),
     "groups[0].tables[0].features", "feature 'T' has no factors"),
    ("table: a count of 0", set_at([*TABLE, "counts", "0|1|0", "A"], 0),
     "groups[0].tables[0].counts.0|1|0.A", "must be at least 1, got 0"),
    # check_consistency: fields that must agree
    ("membership: a node of no group", set_at(["groups", 0, "members"], ["A", "B"]),
     "nodes.C.group", "the node is a member of no group (its group says 0)"),
    ("starts and endings: summary", set_at(["summary", "demonstrations"], 3),
     "summary.demonstrations", "counts disagree: 3 demonstrations, the nodes' starts add up to 2"),
    ("edge counts: a node's count", set_at(["nodes", "B", "count"], 3),
     "nodes.B.count", "counts disagree: the edges from B count 1 and it ended 1 demonstrations, "
                      "so count should be 2, got 3"),
    ("every node ends: a cycle without end",
     lambda d: (set_at(["nodes", "C", "terminal"], 0)(d), set_at(["nodes", "B", "terminal"], 2)(d),
                set_at(["nodes", "B", "count"], 3)(d), d["edges"].append(
                    {"origin": "C", "destination": "C", "trigger": "TIMEOUT", "wait": 1.0,
                     "count": 1})),
     "nodes.C", "no path from this node to a terminal node"),
]


@pytest.mark.parametrize("what, edit, field, message", EDITS, ids=[e[0] for e in EDITS])
def test_each_check_names_the_field_and_the_problem(model, what, edit, field, message):
    err = refusal(check, model, edit, ModelError)
    assert err.field == field and message in err.reason, (what, str(err))
