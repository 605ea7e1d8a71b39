"""Issue 21 at run time: detections judged by their onset against the robot action (the
floors learned through perception), the `recoverable` noise profile, and its sessions
closed-loop through a TCGSelector tree."""
from __future__ import annotations

import dataclasses
import random

import pytest

from sim_humans import PerceptionNoise, profile
from tcg_bt import Observation, PolicySelector
from tcg_bt.demonstrations import Action
from tcg_bt.perception import PerceptionFilter
from tests.sessions import after_pick, decide


def with_onset_floors(model, label, during, after):
    """`model` whose perception of `label` was learned through perception with these floors."""
    p = model.perception
    stats = dataclasses.replace(p.labels[label], onset_floors=(during, after),
                                evidence=(50.0, 20.0))
    return dataclasses.replace(model, perception=dataclasses.replace(
        p, labels={**p.labels, label: stats}))


def settle(sel, t):
    sel.step(t)
    return sel.perception


# --- the onset judgement -------------------------------------------------------------------

def test_a_detection_begun_during_the_action_must_last_its_onset_floor(naming):
    model = with_onset_floors(naming, "CORRECT", 0.6, 0.0)
    sel = PolicySelector(model)
    sel.start(0.0)
    # 0.4 s of CORRECT while the COMMAND is still going on: below the floor of that onset
    sel.observe(Observation("CORRECT", 1.0, 1.4, id=1))
    sel.action_ended("COMMAND", 2.5)
    f = settle(sel, 2.5)
    (r,) = f.responses
    assert r.during is True and r.state == "dropped" and f.spurious == 1
    d = sel.step(sel.deadline)
    assert d.action == "PROMPT"
    assert "dropped CORRECT 1.00-1.40 (0.40 s < 0.60 s, begun during the robot action)" in d.explain()


def test_the_same_detection_begun_after_the_action_has_the_other_floor(naming):
    model = with_onset_floors(naming, "CORRECT", 0.6, 0.0)
    sel = PolicySelector(model)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    sel.observe(Observation("CORRECT", 3.0, 3.4, id=1))
    (r,) = sel.perception.responses
    assert r.during is False and r.state == "accepted"
    assert sel.step(sel.deadline).action == "REWARD"


def test_a_new_action_resets_the_onset_reference(naming):
    f = PerceptionFilter(with_onset_floors(naming, "CORRECT", 0.6, 0.0).perception)
    f.barrier, f.action_end = 0.0, 2.5
    assert f._onset(1.0) is True and f._onset(3.0) is False
    f.barrier, f.action_end = 4.0, None        # the next action began at 4.0, still going on
    assert f._onset(3.0) is None and f._onset(4.5) is True


def test_without_onset_floors_the_onset_changes_nothing(naming):
    # a model learned clean has no onset floors: the gate alone, wherever a detection begins
    stats = naming.perception.get("CORRECT")
    assert not any(stats.onset_floors)
    for start, ended in ((1.0, False), (3.0, True)):
        sel = PolicySelector(naming)
        sel.start(0.0)
        if ended:
            sel.action_ended("COMMAND", 2.5)
        sel.observe(Observation("CORRECT", start, start + stats.gate + 0.01, id=1))
        assert sel.perception.responses[0].state == "accepted"


# --- the recoverable profile ----------------------------------------------------------------

def _detections(rate, seed):
    noise = PerceptionNoise(profile("recoverable").at(rate), random.Random(seed),
                            ("CORRECT", "INCORRECT"))
    real = [Action("CORRECT", 3.0, 4.0, True)]
    return noise, real, noise.apply(real, [Action("COMMAND", 0.0, 2.5)])


def test_recoverable_noise_misses_and_relabels_nothing():
    p = profile("recoverable").at(0.2)
    assert p.miss == p.confusion == 0.0 and p.spurious == p.fragmentation == 0.2
    assert p.onset_latency == (0.0, 0.2) and p.offset_latency == (0.0, 0.4)
    pieces = fragments = 0
    for seed in range(400):
        noise, real, out = _detections(0.2, seed)
        assert noise.report["missed"] == noise.report["confused"] == 0
        mine = [d for d in out if d.source == 0]
        assert {d.label for d in mine} == {"CORRECT"} and 1 <= len(mine) <= 2
        assert all(d.end > d.start for d in mine)
        assert 3.0 <= mine[0].start <= 3.2 + 1e-9 and 4.0 <= mine[-1].end <= 4.4 + 1e-9
        if len(mine) == 2:
            pieces += 1
            assert 0.1 - 1e-3 <= mine[1].start - mine[0].end <= 0.25 + 1e-3
        for d in out:
            if d.source is None:
                fragments += 1
                assert 0.0 <= d.start <= 2.5 + 1.0 and 0.15 - 1e-3 <= d.end - d.start <= 0.45 + 1e-3
    assert 40 < pieces < 120 and 40 < fragments < 120        # about a fifth of each


def test_other_profiles_still_scale_every_kind():
    p = profile("speech").at(0.1)
    assert p.miss == p.confusion == p.spurious == p.fragmentation == 0.1
    assert p.onset_latency == (0.1, 0.05)


# --- closed loop through the tree -------------------------------------------------------------

def test_recoverable_rows_run_through_the_tree_and_every_session_ends():
    from tcg_bt.programs.experiments import (RECOVERABLE_KIND, Config, build_tasks,
                                             recoverable_rows)
    config = dataclasses.replace(Config.quick(), noise_levels=(0.0, 0.2), variants=False,
                                 heldout=0)
    rows = recoverable_rows(config, build_tasks(config), {})
    assert [(r.task, r.noise) for r in rows] == [("object_naming", 0.2), ("packaging", 0.2),
                                                 ("handover", 0.2)]
    for r in rows:
        assert r.kind == RECOVERABLE_KIND and r.not_ended == 0
        assert r.recoverable == r.sessions          # nothing missed, nothing relabelled


def test_the_noisy_tree_human_without_noise_is_the_recording(naming):
    from tcg_bt.bt.replay_tree import replay_tree
    from tcg_bt.programs.experiments import SessionNoise, noisy_tree
    from sim_humans import generate
    for demo in generate("object_naming", 3, 5):
        plain = replay_tree(naming, demo, hz=10)
        quiet = replay_tree(naming, demo, hz=10, build=noisy_tree(demo, SessionNoise(0.0, "k", ())))
        assert quiet.produced == plain.produced and quiet.outcome == plain.outcome


# --- onset windows learned from clean recordings ----------------------------------------------

def test_the_window_pools_the_labels_of_one_action():
    from tcg_bt.perception import LabelPerception, PerceptionModel
    durs = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1)
    model = PerceptionModel({"A": LabelPerception(30, durs, 0.1, None, onsets=(("GO", 1.0, 2.0, 12),)),
                             "B": LabelPerception(30, durs, 0.2, None, onsets=(("GO", 0.5, 1.5, 10),))})
    assert model.onsets("GO") == (0.5, 2.0, 22) and model.onsets("STOP") is None
    # pooled 0.5-2.0 s, widened by each label's own margin and by PACE (a person three times
    # quicker or slower than any in training), whichever is wider
    assert model.window("A", "GO") == pytest.approx((0.5 / 3, 6.0))
    assert model.window("B", "GO") == pytest.approx((0.5 / 3, 6.0))
    narrow = PerceptionModel({"A": LabelPerception(30, durs, 0.1, None, onsets=(("GO", 0.0, 0.05, 22),))})
    assert narrow.window("A", "GO") == pytest.approx((-0.1, 0.15))     # the margin is wider
    few = PerceptionModel({"A": LabelPerception(30, durs, 0.1, None, onsets=(("GO", 1.0, 2.0, 12),))})
    assert few.window("A", "GO") is None                              # 12 < MIN_GATED


def test_where_responses_begin_is_learned_per_robot_action(packaging):
    from sim_humans import generate
    ins = packaging.perception.get("INS")
    (a, lo, hi, n), = [o for o in ins.onsets if o[0] == "PICK"]
    demos = generate("packaging", 30, seed=1)
    since = []
    for d in demos:
        robot = d.robot_actions
        for o in d.transitions:
            k = max(i for i, r in enumerate(robot) if r.start <= o.start)
            if robot[k].label == "PICK":
                since.append(o.start - robot[k].start)
    assert (lo, hi, n) == (pytest.approx(min(since), abs=1e-6), pytest.approx(max(since), abs=1e-6),
                           len(since))
    assert packaging.perception.window("INS", "PICK") == pytest.approx(
        (min(lo - ins.margin, lo / 3), max(hi + ins.margin, hi * 3)))
    assert "after PICK: %d began" % n in packaging.perception.describe()


def test_a_detection_begun_later_in_the_action_than_any_response_must_last_longer(packaging):
    ins = packaging.perception.get("INS")
    lo, hi = packaging.perception.window("INS", "PICK")
    assert ins.out_of_place > ins.gate
    length = (ins.gate + ins.out_of_place) / 2       # passes the gate, not the out-of-place floor
    # begun where inspections begin: a response (the same as before windows were learned)
    sel = after_pick(packaging)
    sel.observe(Observation("INS", hi - 0.1, hi - 0.1 + length, id=1))
    assert sel.perception.responses[0].placed is True
    assert decide(sel).action != "P_DQA"
    # begun later in the PICK than any inspection began: a fragment
    sel = after_pick(packaging, end=hi + 5.0)
    sel.observe(Observation("INS", hi + 0.5, hi + 0.5 + length, id=1))
    d = decide(sel)
    assert d.action == "P_DQA" and sel.counts["spurious"] == 1
    assert f"begun {hi + 0.5:.2f} s into PICK, where no response to it began in training" \
        in d.explain()


def test_after_the_action_ended_any_onset_is_in_place(packaging):
    p = packaging.perception
    lo, hi = p.window("INS", "PICK")
    assert p.in_place("INS", "PICK", hi + 1.0, during=False) is True
    assert p.in_place("INS", "PICK", hi + 1.0, during=True) is False
    assert p.in_place("INS", "PICK", lo - 0.1, during=True) is False
    assert p.in_place("INS", "P_BOX", 1.0) is None       # never answered: nothing to judge by


def test_a_piece_begun_in_place_puts_the_merged_response_there():
    from tcg_bt.perception import LabelPerception, PerceptionModel
    stats = LabelPerception(30, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0), 0.1, 3.0,
                            onsets=(("PICK", 1.0, 2.0, 30),))
    f = PerceptionFilter(PerceptionModel({"INS": stats}))
    f.barrier, f.action, f.action_end = 0.0, "PICK", None
    lo, hi = f.model.window("INS", "PICK")
    what, r = f.report("INS", lo - 0.3, lo - 0.1, None, 1, True)
    assert r.placed is False
    what, r2 = f.report("INS", lo + 0.1, None, None, 2, True)
    assert what == "merged" and r2 is r and r.placed is True


def test_onset_windows_merge_in_any_order_and_survive_the_file(tmp_path):
    from sim_humans import generate
    from tcg_bt.model import dumps, loads
    from tcg_bt.perception import PerceptionCounts
    demos = generate("packaging", 24, seed=3)
    whole = PerceptionCounts()
    parts = [PerceptionCounts() for _ in range(3)]
    for i, d in enumerate(demos):
        whole.add(d)
        parts[i % 3].add(d)
    merged = parts[2].merged(parts[0]).merged(parts[1])
    assert merged.model() == whole.model() and whole.model().get("INS").onsets
    back = PerceptionCounts.from_dict(whole.to_dict())
    assert back.model() == whole.model()
    # statistics kept before onsets were counted learn no window, merged or not
    old = whole.to_dict()
    del old["onsets"]
    stale = PerceptionCounts.from_dict(old).merged(parts[0])
    assert all(not p.onsets for p in stale.model().labels.values())
    from tcg_bt import learn
    model = learn(demos, ["INS"])
    assert loads(dumps(model)).perception == model.perception


def test_learning_from_files_counts_the_same_windows(tmp_path):
    from sim_humans import generate
    from sim_humans.operator import write_set
    from tcg_bt import learn
    from tcg_bt.demonstrations import read_demonstrations
    from tcg_bt.programs.cli import main
    demos = generate("handover", 30, seed=4)
    write_set(demos, tmp_path / "d")
    out = tmp_path / "m.yaml"
    assert main(["learn", str(tmp_path / "d"), "--transitions", "Reach_Out,wave_Off",
                 "-o", str(out)]) == 0
    from tcg_bt import load_model
    read, _ = read_demonstrations([tmp_path / "d"], ["Reach_Out", "wave_Off"])
    assert load_model(out).perception == learn(read, ["Reach_Out", "wave_Off"]).perception
    assert load_model(out).perception.get("Reach_Out").onsets


def test_malformed_onsets_name_the_field():
    from tcg_bt.perception import PerceptionModel
    d = {"labels": {"INS": {"count": 30, "durations": [1, 2, 3, 4, 5, 6, 7], "margin": 0.5,
                            "gap": None, "onsets": [["PICK", 1.0, 0.5, 3]]}}}
    with pytest.raises(ValueError) as e:
        PerceptionModel.from_dict(d)
    assert e.value.args == ("perception.labels.INS.onsets",
                            "expected [[action, earliest, latest, count], ...]")


# --- one response at a time -----------------------------------------------------------------

def test_turns_answered_twice_are_counted_and_merge(naming):
    from sim_humans import generate
    from tcg_bt.perception import PerceptionCounts
    p = naming.perception
    assert {a for a, _, _ in p.turns} == {"COMMAND", "PROMPT"} and all(two == 0 for *_, two in p.turns)
    assert p.one_at_a_time("COMMAND") and not p.one_at_a_time("REWARD")
    demos = generate("object_naming", 20, seed=2)
    whole, a, b = PerceptionCounts(), PerceptionCounts(), PerceptionCounts()
    for i, d in enumerate(demos):
        whole.add(d)
        (a if i % 2 else b).add(d)
    assert b.merged(a).model() == whole.model()
    # a second response in any turn of any action: the task's people give them
    seconds = dataclasses.replace(p, turns=(("COMMAND", 80, 0), ("PROMPT", 150, 1)))
    assert not seconds.one_at_a_time("COMMAND")
    assert "COMMAND answered" in p.describe()


def test_of_two_responses_to_an_action_answered_once_a_short_one_yields(naming):
    # training never had two responses in one turn: a CORRECT heard, then a short INCORRECT
    # (shorter than most real answers) within the window: the CORRECT decides
    stats = naming.perception.get("INCORRECT")
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    sel.observe(Observation("CORRECT", 2.6, 3.5, id=1))
    sel.observe(Observation("INCORRECT", 3.6, 3.6 + stats.doubt - 0.05, id=2))
    d = decide(sel)
    assert d.action == "REWARD" and d.context["T"] == "CORRECT"
    assert "set aside weak INCORRECT 3.60-" in d.explain()
    # a short response alone counts as soon as without the perception model (a quick
    # person's answer is answered at once: only a doubted one keeps the node listening)
    end = 2.6 + naming.perception.get("CORRECT").doubt - 0.05
    for perception in (True, False):
        sel = PolicySelector(naming, perception=perception)
        sel.start(0.0)
        sel.action_ended("COMMAND", 2.5)
        sel.observe(Observation("CORRECT", 2.6, end, id=1))
        d = decide(sel)
        assert d.action == "REWARD"
        assert d.time == pytest.approx(end + naming.trigger_wait[("COMMAND", "CORRECT")])
        if perception:      # explain says what happened: it did not keep the node listening
            assert "counted, no other response to weigh it against" in d.explain()
            assert "listened to the end of the window" not in d.explain()
