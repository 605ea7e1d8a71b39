"""Incremental learning: statistics that merge give the model of everything at once."""
import pytest

from sim_humans.operator import generate
from tcg_bt import ModelError, learn
from tcg_bt.learning import fit
from tcg_bt.learning.statistics import Statistics, count


def test_shards_merge_in_any_order():
    demos = generate("packaging", 30, 5)
    shards = [demos[i::3] for i in range(3)]
    stats = [count(s, ["INS"], 0.05) for s in shards]
    a = stats[0].merged(stats[1]).merged(stats[2])
    b = stats[2].merged(stats[0]).merged(stats[1])
    assert fit(a) == fit(b) == learn(demos, ["INS"])
    # the plain-data form round-trips exactly
    assert Statistics.from_dict(a.to_dict()).to_dict() == a.to_dict()


def test_a_kept_block_reads_back_as_counted():
    demos = generate("object_naming", 20, 4)
    stats = count(demos, ["CORRECT", "INCORRECT"], 0.05, perceived=True, clean=demos[:3])
    assert Statistics.from_dict(stats.to_dict()).to_dict() == stats.to_dict()


@pytest.mark.parametrize("edit, field, message", [
    (lambda d: d["clean_sequences"][0][1][0].__setitem__(0, "NOPE"), "statistics.clean_sequences[0]",
     "expected [count, [[action, trigger, relation, next], ...]] of known actions"),
    (lambda d: d["clean_sequences"][0].__setitem__(0, "x"), "statistics",
     "malformed statistics (ValueError: invalid literal for int() with base 10: 'x')"),
    (lambda d: d["clean"].__setitem__("labels", 3), "statistics.clean", "malformed perception statistics"),
])
def test_malformed_perceived_counts_are_refused_naming_their_field(edit, field, message):
    # what check_statistics leaves to the reader (an IndexError once, not a ModelError)
    demos = generate("object_naming", 20, 4)
    d = count(demos, ["CORRECT", "INCORRECT"], 0.05, perceived=True, clean=demos[:3]).to_dict()
    edit(d)
    with pytest.raises(ModelError) as err:
        Statistics.from_dict(d)
    assert err.value.field == field and err.value.reason == message


def test_a_block_kept_before_decided_waits_were_counted_decides_at_the_window():
    from tests.policy.test_session import _handover
    model = _handover()
    from tcg_bt.demonstrations import Action as A, Demonstration as D
    demos = [D("a", [A("OFFER", 0, 2), A("TAKE", 1.5, 3.5, True), A("HOLD", 2.25, 4),
                     A("RELEASE", 6.5, 7.5)]),
             D("b", [A("OFFER", 0, 2), A("TAKE", 2.5, 3.75, True), A("RELEASE", 3, 4)]),
             D("c", [A("OFFER", 0, 2), A("RETRACT", 4.5, 6)])]
    d = count(demos, ["TAKE"], 0.05).to_dict()
    assert d["nodes"]["OFFER"]["decided"] == {"TAKE": ["3/4", 2]}     # 0.25 and 0.5 s
    assert fit(Statistics.from_dict(d)).nodes["OFFER"].decides == {"TAKE": 0.375}
    del d["nodes"]["OFFER"]["decided"]                  # as kept before: unknown, not none
    old = Statistics.from_dict(d)
    assert old.nodes["OFFER"].decided is None and "decided" not in old.to_dict()["nodes"]["OFFER"]
    merged = old.merged(count(demos, ["TAKE"], 0.05))
    assert merged.nodes["OFFER"].decided is None
    assert fit(merged).nodes["OFFER"].decides == {} and model.nodes["OFFER"].decides
