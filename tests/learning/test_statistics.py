"""Incremental learning: statistics that merge give the model of everything at once."""
from sim_humans.operator import generate
from tcg_bt import learn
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
