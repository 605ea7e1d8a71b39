from __future__ import annotations

import math
import random
from pathlib import Path

import pytest

from sim_humans import TRANSITIONS, Receiver, demonstrate
from sim_humans.operator import generate
from tcg_bt import InputError, learn, load_model, save_model
from tcg_bt.demonstrations import read_demonstrations
from tcg_bt.demonstrations import Action as A
from tcg_bt.demonstrations import Demonstration as D
from tcg_bt.learning import update
from tcg_bt.model import dumps, loads
from tcg_bt.policy import PolicySelector, predict
from tcg_bt.programs.cli import main
from tcg_bt.replay import replay, replay_one
from tcg_bt.learning.statistics import count
from tests.sessions import draw
from tests.toy import fig2_demos


def test_fig2_structure():
    m = learn(fig2_demos(), ["x"])
    assert set(m.nodes) == {"A", "B", "C"}
    edges = {(e.origin, e.destination, e.trigger) for e in m.edges}
    assert edges == {("A", "A", "x"), ("A", "B", "x"), ("A", "C", "x"), ("B", "B", "TIMEOUT")}
    assert m.nodes["A"].start == 2 and not m.nodes["A"].is_terminal
    assert m.nodes["B"].is_terminal and m.nodes["C"].is_terminal
    # (A, x) leads to three actions: perceptual aliasing, drawn red in the DOT output
    assert ('"A" -> "B" [label="x", color=red' in m.to_dot())
    assert '"B" -> "B" [label="T/O"]' in m.to_dot()


def _ctx(L, T, R, K, H="START"):
    return {"L": L, "T": T, "R": R, "K": str(K), "H": H}


def test_fig2_selection_finishes_vs_before():
    m = learn(fig2_demos(), ["x"])
    # after the first A, x overlapping (oi) or after (bi, seen from the response) both lead
    # to A: one ITR factor
    assert predict(m, _ctx("A", "x", "oi", 1)).action == "A"
    assert predict(m, _ctx("A", "x", "bi", 1)).action == "A"
    g = m.group_of("A")
    assert g.factors["R"]["oi"] == g.factors["R"]["bi"]
    # a stale x from before the action (b, seen only when B timed out) shares no context
    # with them: no evidence of one meaning, so no merge
    assert g.factors["R"]["b"] != g.factors["R"]["oi"]
    # after the second A: finishes -> B, after -> C: distinct factors (the paper's Fig. 2(c)
    # names them from A's side, fi and b; seen from the response, as here, they are f and bi)
    assert predict(m, _ctx("A", "x", "f", 2)).action == "B"
    assert predict(m, _ctx("A", "x", "bi", 2)).action == "C"
    assert g.factors["R"]["f"] != g.factors["R"]["bi"]


def run_session(model, responses, durations, until=100.0, dt=0.01, **kw):
    """Tick a PolicySelector on a fixed step, robot actions lasting `durations[label]`,
    and `responses[k]` = (label, start offset, end offset) for the k-th robot action."""
    sel = PolicySelector(model, **kw)
    t = 0.0
    d = sel.start(t)
    produced = [d.action]
    begun, pending = t, []
    running = True

    def schedule(k, t0):
        for lab, s, e in responses.get(k, ()):
            pending.append([lab, t0 + s, t0 + e, False])

    schedule(0, t)
    while not sel.ended and t < until:
        t = round(t + dt, 6)
        if running and t >= begun + durations[produced[-1]]:
            sel.action_ended(produced[-1], t)
            running = False
        for p in pending:
            if not p[3] and t >= p[1]:
                from tcg_bt import Observation
                sel.observe(Observation(p[0], p[1]))
                p[3] = True
            if p[3] is True and p[2] is not None and t >= p[2]:
                from tcg_bt import Observation
                sel.observe(Observation(p[0], p[1], p[2]))
                p[3] = "done"
        d = sel.step(t)
        if d is not None and d.action is not None:
            produced.append(d.action)
            begun, running = t, True
            schedule(len(produced) - 1, t)
    return sel, produced


def test_fig2_session_b_is_terminal_and_still_followed_by_b():
    m = learn(fig2_demos(), ["x"])
    durations = {"A": 2.0, "B": 2.0, "C": 1.5}
    sel, produced = run_session(m, {0: [("x", 1.5, 3.0)], 1: [("x", 1.0, 2.0)]}, durations)
    assert produced == ["A", "A", "B", "B"]
    assert sel.outcome == "success"
    sel, produced = run_session(m, {0: [("x", 3.0, 3.5)], 1: [("x", 2.5, 3.0)]}, durations)
    assert produced == ["A", "A", "C"]
    assert sel.outcome == "success"


def test_mean_duration_counted_once_per_occurrence():
    d1 = D("a", [A("X", 0, 2), A("X", 3, 7)])
    d2 = D("b", [A("X", 0, 6)])
    m = learn([d1, d2], [])
    assert m.nodes["X"].duration == pytest.approx(4.0)   # (2 + 4 + 6) / 3, not per demo
    assert m.nodes["X"].count == 3


def test_zero_length_actions_and_shared_starts():
    d = D("z", [A("C", 0, 0), A("R", 0, 0.5, True), A("P", 1, 1)])
    m = learn([d], ["R"])
    assert m.start_node == "C"
    assert m.nodes["C"].duration == 0.0
    assert {(e.origin, e.destination, e.trigger) for e in m.edges} == {("C", "P", "R")}


def test_backoff_on_unseen_context_drops_the_index_first():
    m = learn(fig2_demos(), ["x"])
    # A never happened a 7th time: the occurrence index is dropped, the relation kept
    d = predict(m, _ctx("A", "x", "f", 7))
    assert d.backoff == 1 and "K" not in d.features and d.action == "B"
    # an unseen relation generalises to the seen ones that agree on the deciding end point
    # (ee: it ended before A did, unlike the bi that led to C)
    d = predict(m, _ctx("A", "x", "s", 2))
    assert d.action == "B" and "by its end points (ee)" in d.reason and d.backoff == 0
    # a relation value with no neighbours at all: back off past it, keeping the count
    d = predict(m, _ctx("A", "x", "none", 2))
    assert d is not None and "R" not in d.features and d.features == ("L", "K") and d.backoff >= 1


def test_bad_tolerance_and_fallback():
    with pytest.raises(InputError, match="tolerance"):
        learn(fig2_demos(), ["x"], tolerance=math.nan)
    with pytest.raises(InputError, match="fallback 'Z'"):
        learn(fig2_demos(), ["x"], fallback="Z")


SETS = {"object_naming": ["CORRECT", "INCORRECT"], "packaging": ["INS"]}


@pytest.mark.parametrize("task", sorted(SETS))
def test_update_equals_learning_from_everything(task):
    demos = generate(task, 40, 11)
    trans = SETS[task]
    whole = learn(demos, trans, keep_statistics=True)
    for seed in range(6):
        rng = random.Random(seed)
        shuffled = rng.sample(demos, len(demos))
        cut = rng.randint(1, len(demos) - 1)
        first = learn(shuffled[:cut], trans, keep_statistics=True, check=False)
        # through the file, as `tcg-bt learn --update` does
        first = loads(dumps(first))
        both = update(first, shuffled[cut:], trans, check=False)
        assert both == whole and dumps(both) == dumps(whole), (seed, cut)
        # the chosen contexts (model selection by leave-one-out) are the same too
        assert [g.selection for g in both.groups] == [g.selection for g in whole.groups]


def test_update_needs_statistics_and_the_same_tolerance():
    demos = generate("packaging", 6, 2)
    with pytest.raises(InputError, match="keeps no statistics"):
        update(learn(demos, ["INS"]), demos)
    s1 = count(demos, ["INS"], 0.05)
    s2 = count(demos, ["INS"], 0.1)
    with pytest.raises(InputError, match="cannot merge statistics counted with tolerance 0.1"):
        s1.merged(s2)


def test_cli_update(tmp_path, capsys):
    from sim_humans.operator import write_set
    from tcg_bt.programs.cli import main
    demos = generate("object_naming", 30, 8)
    write_set(demos[:12], tmp_path / "old")
    write_set(demos[12:], tmp_path / "new")
    write_set(demos, tmp_path / "all")
    t = "CORRECT,INCORRECT"
    assert main(["learn", str(tmp_path / "old"), "--transitions", t, "--keep-statistics",
                 "-o", str(tmp_path / "m1.yaml")]) == 0
    assert main(["learn", "--update", str(tmp_path / "m1.yaml"), str(tmp_path / "new"),
                 "-o", str(tmp_path / "m2.yaml")]) == 0
    assert main(["learn", str(tmp_path / "all"), "--transitions", t, "--keep-statistics",
                 "-o", str(tmp_path / "m3.yaml")]) == 0
    m2, m3 = load_model(tmp_path / "m2.yaml"), load_model(tmp_path / "m3.yaml")
    # equal but for the sources the summary names
    m2.summary["sources"] = m3.summary["sources"] = []
    m2.statistics["sources"] = m3.statistics["sources"] = []
    assert m2 == m3
    # without statistics: a clear error, exit 2, nothing written
    assert main(["learn", str(tmp_path / "old"), "--transitions", t, "-o", str(tmp_path / "m4.yaml")]) == 0
    capsys.readouterr()
    assert main(["learn", "--update", str(tmp_path / "m4.yaml"), str(tmp_path / "new"),
                 "-o", str(tmp_path / "m5.yaml")]) == 2
    assert (f"{tmp_path / 'm4.yaml'}, field 'statistics': the model keeps no statistics"
            in capsys.readouterr().err)
    assert not (tmp_path / "m5.yaml").exists()
    save_model(m2, tmp_path / "m6.yaml")
    assert load_model(tmp_path / "m6.yaml") == m2


def test_model_selection_prefers_the_context_that_generalises(naming_sets):
    """Cause 6: with five demonstrations a spurious smaller context (T+K) is as unambiguous
    as L+T+K; it must not win by order, and the choice is recorded with its runner-up."""
    train, held = naming_sets
    m = learn(draw(train, 5, 5000), ["CORRECT", "INCORRECT"])
    g = m.group_of("PROMPT")
    assert "L" in g.features and g.selection["criterion"] == "leave-one-out"
    assert {"score", "runner_up", "runner_up_score"} <= set(g.selection)
    assert "runner-up" in m.describe()
    # REWARD is never followed by a prompt, however few demonstrations
    for d in held:
        r = replay_one(m, d)
        assert "REWARD" not in r.produced[:-1] or r.produced[r.produced.index("REWARD") + 1:] == []


ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tcg_bt" / "data" / "handover"


def test_shipped_model_is_what_the_shipped_demos_learn(tmp_path, monkeypatch):
    """The user guide's command (docs/user-guide.md) regenerates models/handover.yaml."""
    from tcg_bt import load_model
    monkeypatch.chdir(ROOT)
    out = tmp_path / "handover.yaml"
    assert main(["learn", "tcg_bt/data/handover/train", "--transitions", "Reach_Out,wave_Off",
                 "-o", str(out)]) == 0
    assert load_model(ROOT / "models" / "handover.yaml") == load_model(out)


def test_tcg_learns_the_end_point_rule_and_the_count():
    train, _ = read_demonstrations([DATA / "train"], TRANSITIONS["handover"])
    val, _ = read_demonstrations([DATA / "validation"], TRANSITIONS["handover"])
    model = learn(train, TRANSITIONS["handover"])
    report = replay(model, val)
    assert report.reproduced == len(val) == 20
    # unseen counts: every session that gives up does so after exactly 3 retractions
    assert all(r.produced.count("Retract_Arm") == 3 for r in report.results
               if r.produced[-1] == "say_Sorry")
    # nobody ever reaches: three offers, three retractions, give up; the context-free
    # baseline cannot count the retractions and offers on
    silent = demonstrate("handover", random.Random(3), Receiver.scripted("none, none, none"))
    assert replay(model, [silent]).reproduced == 1
    fsm = learn(train, TRANSITIONS["handover"], features=("L", "T"))
    (r,) = replay(fsm, [silent]).results
    assert not r.match and r.produced[:7] == [a.label for a in silent.robot_actions][:6] + ["Offer_Item"]
    # and neither baseline can tell a reach that began during the offer from a later one
    early = demonstrate("handover", random.Random(3), Receiver.scripted("reach@overlap, reach@during, reach"))
    assert replay(model, [early]).reproduced == 1
    for options in ({"features": ("L", "T")}, {"relations": "point"}):
        (r,) = replay(learn(train, TRANSITIONS["handover"], **options), [early]).results
        assert r.produced[1] == "Release_Grip" != r.recorded[1] == "Retract_Arm"


def test_update_reads_null_options_as_not_given(tmp_path):
    # the statistics check accepts `options: null` (not given); update fitted it with .get
    from tcg_bt.learning import update
    from tcg_bt.model import from_dict, to_dict
    from sim_humans import TRANSITIONS, generate
    demos = generate("object_naming", 6, 3)
    m = learn(demos[:4], TRANSITIONS["object_naming"], keep_statistics=True)
    d = to_dict(m)
    d["statistics"]["options"] = None
    merged = update(from_dict(d), demos[4:], TRANSITIONS["object_naming"])
    assert merged.nodes.keys() == learn(demos, TRANSITIONS["object_naming"]).nodes.keys()


def test_a_rule_that_reads_all_five_features_is_learned_whole():
    """No four of the five features decide these decisions (the target is the parity of all
    five): the whole context is offered, and every training context is then predicted as
    demonstrated (it was MAX_CONTEXT = 4 features at most, the least ambiguous four)."""
    import itertools
    from collections import Counter

    from tcg_bt.context import FEATURES
    from tcg_bt.learning import learn_group
    from tcg_bt.model import Group
    values = {"L": ("A", "B"), "T": ("x", "TIMEOUT"), "R": ("b", "none"), "K": ("1", "2"),
              "H": ("A/x", "B/TIMEOUT")}
    examples = Counter()
    for combo in itertools.product(*(values[f] for f in FEATURES)):
        parity = sum(combo[i] == values[f][1] for i, f in enumerate(FEATURES)) % 2
        examples[(combo, "Y" if parity else "Z")] += 2
    group = learn_group(("A", "B"), examples, FEATURES, "allen",
                        lambda label, trigger, g: {"Y": 1, "Z": 1},
                        {"A": {"Y", "Z"}, "B": {"Y", "Z"}})
    assert isinstance(group, Group) and set(group.features) == set(FEATURES)
    assert group.ambiguous == 0
