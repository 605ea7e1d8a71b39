"""The perception model (issue 12): learned statistics, merge, gate, bounded hold, identity,
the noise kinds each on its own, recoverable sessions, and the command-line switches."""
from __future__ import annotations

import dataclasses
import random

import pytest

from sim_humans import PerceptionNoise, corrupt_demonstration, generate, profile
from sim_humans.operator import TRANSITIONS, write_set
from tcg_bt import Observation, PolicySelector, learn
from tcg_bt.demonstrations import Action, Demonstration, read_demonstrations
from tcg_bt.errors import ModelError
from tcg_bt.learning import update
from tcg_bt.model import dumps, loads, to_dict
from tcg_bt.perception import (CLEAN_WEIGHT, PACE, LabelPerception, PerceptionCounts,
                               PerceptionFilter, PerceptionModel, bin_edge, clean_evidence,
                               filter_spans, fragment_floor, learn_perception)
from tcg_bt.programs.cli import main
from tcg_bt.learning.statistics import count
from tests.sessions import after_pick, decide




def test_learned_statistics_describe_the_training_responses(naming, packaging):
    ins = packaging.perception.get("INS")
    durations = sorted(a.duration for d in generate("packaging", 30, seed=1) for a in d.transitions)
    assert ins.count == len(durations) and ins.minimum == pytest.approx(durations[0])
    assert ins.durations[-1] == pytest.approx(durations[-1])
    assert 0 < ins.gate < ins.minimum and ins.margin >= 2 * packaging.tolerance
    assert ins.gap is not None and ins.gap > 1.0
    assert set(naming.perception.labels) == {"CORRECT", "INCORRECT"}
    assert "perception" in naming.describe() and "gate" in naming.describe()


def test_perception_model_is_the_same_whatever_the_order_of_the_files(tmp_path):
    demos = generate("packaging", 20, seed=4)
    write_set(demos, tmp_path)
    files = sorted(tmp_path.iterdir())
    a, _ = read_demonstrations(files, ["INS"])
    b, _ = read_demonstrations(list(reversed(files)), ["INS"])
    shuffled = list(a)
    random.Random(3).shuffle(shuffled)
    models = [learn(x, ["INS"]) for x in (a, b, shuffled)]
    assert models[0].perception == models[1].perception == models[2].perception
    assert dumps(models[0]) == dumps(models[1]) == dumps(models[2])
    # and within one demonstration, whatever the order of its actions
    rev = [dataclasses.replace(d) for d in demos]
    for d in rev:
        d.actions = list(reversed(d.actions))
    assert learn_perception(rev, ["INS"]) == learn_perception(demos, ["INS"])


def test_model_file_keeps_the_perception_model_and_old_files_still_load(naming):
    again = loads(dumps(naming))
    assert again == naming and again.perception == naming.perception
    old = to_dict(naming)
    del old["perception"]
    import yaml
    m = loads(yaml.safe_dump(old))
    assert m.perception is None
    assert PolicySelector(m).perception is None        # nothing to filter with
    bad = to_dict(naming)
    bad["perception"]["labels"]["CORRECT"]["margin"] = -1
    with pytest.raises(ModelError, match="perception.labels.CORRECT.margin"):
        loads(yaml.safe_dump(bad))



def test_a_short_finished_detection_is_dropped_as_spurious(packaging):
    gate = packaging.perception.get("INS").gate
    # a fragment during the PICK, shorter than any inspection: without the model it reads as
    # an inspection ended during the PICK
    plain = after_pick(packaging, perception=False)
    plain.observe(Observation("INS", 1.0, 1.0 + gate / 2, id=1))
    assert decide(plain).action != "P_DQA"
    sel = after_pick(packaging)
    sel.observe(Observation("INS", 1.0, 1.0 + gate / 2, id=1))
    d = decide(sel)
    assert d.action == "P_DQA" and sel.counts["spurious"] == 1
    assert "dropped INS" in d.explain()


def test_a_long_enough_detection_counts(packaging):
    gate = packaging.perception.get("INS").gate
    plain, sel = after_pick(packaging, perception=False), after_pick(packaging)
    for s in (plain, sel):
        s.observe(Observation("INS", 1.0, 1.0 + gate + 0.3, id=1))
    assert decide(sel).action == decide(plain).action != "P_DQA"
    assert sel.counts["spurious"] == 0


def test_confidence_moves_the_gate():
    # a narrow spread: the gate is the minimum less the margin, below a third of the minimum
    p = LabelPerception(10, (1.0, 1.1, 1.2, 1.5, 2.0, 2.5, 3.0), margin=0.85)
    assert p.required() == p.gate == pytest.approx(0.15)
    assert p.required(0.5) == pytest.approx(0.15)
    assert p.required(1.0) == pytest.approx(0.1125) and p.required(0.0) == pytest.approx(1.0)
    # a doubtful detection may be asked to last longer than a third of the minimum; a
    # confident one never is (a person three times quicker than any seen is still heard)
    q = LabelPerception(30, (1.0, 1.1, 1.2, 1.5, 2.0, 2.5, 3.0), margin=0.2)
    assert q.gate == pytest.approx(1 / PACE) and q.required(1.0) <= 1 / PACE
    assert q.required(0.1) > 1 / PACE
    # a wide margin (people of very different paces): a confident fragment is still a fragment
    wide = LabelPerception(30, (1.6, 2, 3, 5, 8, 10, 12), margin=1.0)
    assert wide.gate == pytest.approx(1.6 / PACE) and wide.required(1.0) == pytest.approx(0.4)



def test_pieces_of_one_response_are_merged(naming):
    merge = naming.perception.merge("INCORRECT")
    assert merge > 0.2
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    sel.observe(Observation("INCORRECT", 3.0, 3.3, id="a"))
    sel.observe(Observation("INCORRECT", 3.3 + merge / 2, 4.0, id="b"))
    d = decide(sel)
    assert d.action == "PROMPT" and d.context["T"] == "INCORRECT"
    assert len(sel.observations) == 1
    assert (sel.observations[0].start, sel.observations[0].end) == (3.0, 4.0)
    assert sel.perception.merged == 1 and sel.counts["spurious"] == 0


def test_distant_pieces_stay_apart_and_a_merge_never_shortens():
    m = PerceptionModel({"X": LabelPerception(5, (1.0,) * 7, 0.1, gap=2.0)}, max_dropout=0.5)
    assert m.merge("X") == 0.5
    kept = filter_spans(m, [("X", 0.0, 1.5), ("X", 1.8, 3.0), ("X", 4.0, 5.0), ("X", 5.6, 5.7)])
    assert kept == [("X", 0.0, 3.0), ("X", 4.0, 5.0)]   # the last piece is short and too far
    f = PerceptionFilter(m)
    f.report("X", 0.0, None, None, 1, True)
    f.report("X", 0.2, 0.4, None, 2, True)               # a fragment inside the open response
    assert f.responses[0].end is None and len(f.responses) == 1



def test_a_decision_waits_for_a_young_detection_that_would_change_it(packaging):
    gate = packaging.perception.get("INS").gate
    sel = after_pick(packaging)
    base = sel.deadline
    onset = base - gate / 2                                  # began just before the deadline
    sel.observe(Observation("INS", onset, id=1))
    held = sel.deadline
    assert base < held <= base + packaging.perception.get("INS").margin
    assert sel.step(base) is None                            # not yet: too young to judge
    d = decide(sel)
    assert d.time == pytest.approx(min(onset + gate, held))
    assert d.action == "P_BOX" and "held" in d.explain()     # still running: the box


def test_the_hold_is_bounded_by_the_margin(packaging):
    model = dataclasses.replace(packaging)
    model.perception = PerceptionModel(
        {"INS": LabelPerception(30, (3.0, 3.5, 4, 5, 6, 8, 10), margin=0.2, gap=3.0)})
    sel = after_pick(model)
    base = sel.deadline
    sel.observe(Observation("INS", base - 0.05, id=1))      # needs 2.8 s to count
    assert sel.deadline == pytest.approx(base + 0.2)
    d = decide(sel)
    assert d.time == pytest.approx(base + 0.2) and d.action == "P_DQA"
    assert "held 0.20 s" in d.explain() and "too young" in d.explain()


def test_no_hold_when_the_detection_cannot_change_the_decision(naming):
    sel = PolicySelector(naming)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    sel.observe(Observation("INCORRECT", 3.0, 3.8, id=1))    # answered: wait for it to end
    base = sel.deadline
    sel.observe(Observation("INCORRECT", base - 0.05, id=2))  # a young INCORRECT changes nothing
    assert sel.deadline == base


def _inspections(durations):
    """One packaging-like demonstration per duration: a PICK, then an inspection."""
    from tcg_bt.demonstrations import Demonstration
    out = []
    for i, d in enumerate(durations):
        out.append(Demonstration(f"d{i}", [Action("PICK", 0.0, 2.0), Action("INS", 2.5, 2.5 + d, True)]))
    return out


def test_the_gate_leaves_room_for_a_quicker_person():
    import math
    # inspectors of very different paces (1.5 .. 12 s, evenly on a log scale) against ones
    # who all take about a second: the wider the spread, the further below the shortest
    # seen a new person's inspection may fall
    wide = [1.5 * 8 ** (i / 39) for i in range(40)]
    narrow = [0.9 + 0.3 * i / 39 for i in range(40)]
    w = learn_perception(_inspections(wide), ["INS"]).get("INS")
    n = learn_perception(_inspections(narrow), ["INS"]).get("INS")
    assert w.gate / w.minimum < 0.5 and n.gate / n.minimum <= 1 / PACE + 1e-9
    sd = math.log(8) / math.sqrt(12)       # of a log-uniform spread over 8-fold
    assert w.gate == pytest.approx(min(w.minimum * math.exp(-1.75 * sd), w.minimum / PACE), rel=0.05)
    # whatever the spread, a person three times quicker than the quickest seen passes
    for stats in (w, n):
        assert stats.gate <= stats.minimum / 3 + 1e-9



def after_command(model, perception=True, end=2.5):
    """An object-naming session at the decision after its COMMAND (0 .. end)."""
    sel = PolicySelector(model, perception=perception)
    sel.start(0.0)
    sel.action_ended("COMMAND", end)
    return sel


def test_weak_is_short_and_doubted(naming):
    stats = naming.perception.get("CORRECT")
    assert stats.gate < stats.doubt == stats.durations[2] < stats.durations[3]
    f = PerceptionFilter(naming.perception)
    short = stats.gate + 0.5 * (stats.doubt - stats.gate)
    assert f.weak(Observation("CORRECT", 1.0, 1.0 + short, confidence=0.3))
    assert not f.weak(Observation("CORRECT", 1.0, 1.0 + stats.doubt, confidence=0.3))
    assert not f.weak(Observation("CORRECT", 1.0, confidence=0.3))   # still going on
    # duration alone never makes a response weak: a quick person's answer is as short
    assert not f.weak(Observation("CORRECT", 1.0, 1.0 + short))
    assert not f.weak(Observation("CORRECT", 1.0, 1.0 + short, confidence=0.9))


def test_a_weak_response_yields_to_a_later_one_that_is_not(naming):
    # a doubtful fragment heard as CORRECT as the COMMAND ends (long enough to pass the gate,
    # shorter than most real answers), then the child's real INCORRECT, within the window
    sel = after_command(naming)
    sel.observe(Observation("CORRECT", 2.6, 3.08, confidence=0.3, id=1))
    assert sel.deadline > 3.08 + naming.trigger_wait[("COMMAND", "CORRECT")]   # keeps listening
    sel.observe(Observation("INCORRECT", 4.0, confidence=0.9, id=2))
    sel.observe(Observation("INCORRECT", 4.0, 4.9, confidence=0.9, id=2))
    d = decide(sel)
    assert d.action == "PROMPT" and d.context["T"] == "INCORRECT"
    assert "set aside weak CORRECT 2.60-3.08" in d.explain()
    # without the perception model the fragment triggers at once
    plain = after_command(naming, perception=False)
    plain.observe(Observation("CORRECT", 2.6, 3.08, confidence=0.3, id=1))
    assert decide(plain).action == "REWARD"


def test_a_weak_response_alone_still_counts_at_the_end_of_the_window(naming):
    sel = after_command(naming)
    sel.observe(Observation("CORRECT", 2.6, 3.08, confidence=0.3, id=1))
    d = decide(sel)
    assert d.action == "REWARD"
    assert d.time == pytest.approx(2.5 + naming.nodes["COMMAND"].timeout)
    assert "weak CORRECT 2.60-3.08: listened to the end of the window" in d.explain()


def test_a_weak_response_never_outweighs_one_that_is_not(naming):
    sel = after_command(naming)
    sel.observe(Observation("CORRECT", 2.6, 3.5, confidence=0.9, id=1))   # a real answer
    sel.observe(Observation("INCORRECT", 3.6, 4.1, confidence=0.2, id=2))  # a doubtful fragment
    d = decide(sel)
    assert d.action == "REWARD" and d.context["T"] == "CORRECT"
    plain = after_command(naming, perception=False)           # the latest counts without it
    plain.observe(Observation("CORRECT", 2.6, 3.5, id=1))
    plain.observe(Observation("INCORRECT", 3.6, 4.1, id=2))
    assert decide(plain).action == "PROMPT"


def test_a_short_clean_response_after_another_decides_as_without_the_model(naming):
    # issue 20: a genuine short answer after a longer one (no confidence: clean input) is
    # the latest response, with the perception model as without it, where training had
    # turns answered twice (issue 21: where it never had, of two at most one is real, and
    # the short one yields: tests/perception/test_run_filter.py)
    twice = dataclasses.replace(naming, perception=dataclasses.replace(
        naming.perception, turns=(("COMMAND", 80, 3), ("PROMPT", 150, 0))))
    for model, perception in ((twice, True), (naming, False)):
        sel = after_command(model, perception=perception)
        sel.observe(Observation("CORRECT", 2.6, 3.5, id=1))
        sel.observe(Observation("INCORRECT", 3.6, 4.1, id=2))
        assert decide(sel).action == "PROMPT"



@pytest.mark.parametrize("perception", [True, False])
def test_a_fragment_near_a_real_onset_never_shortens_it(naming, perception):
    sel = PolicySelector(naming, perception=perception)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    sel.observe(Observation("INCORRECT", 3.0, id="real"))
    sel.observe(Observation("INCORRECT", 3.02, 3.1, id="fragment"))   # within the tolerance
    real = [o for o in (sel.perception.responses if perception else sel.observations)
            if o.start == 3.0]
    assert len(real) == 1 and real[0].end is None
    sel.observe(Observation("INCORRECT", 3.0, 4.0, id="real"))
    assert real[0].end == 4.0


def test_without_identity_an_offset_closes_the_onset_it_matches(naming):
    sel = PolicySelector(naming, perception=False)
    sel.start(0.0)
    sel.action_ended("COMMAND", 2.5)
    sel.observe(Observation("INCORRECT", 3.0))
    sel.observe(Observation("INCORRECT", 3.0, 3.6))
    assert len(sel.observations) == 1 and sel.observations[0].end == 3.6


def test_switching_the_model_off_gives_the_plain_selector(packaging):
    sel = PolicySelector(packaging, perception=False)
    assert sel.perception is None and sel.counts["spurious"] == 0


def test_demos_through_a_profile(tmp_path, capsys):
    assert main(["demos", "object_naming", str(tmp_path / "d"), "--n", "5", "--seed", "2",
                 "--perception", "speech"]) == 0
    assert "perception speech" in capsys.readouterr().err
    noisy, _ = read_demonstrations([tmp_path / "d"], TRANSITIONS["object_naming"])
    assert len(noisy) == 5
    assert main(["demos", "object_naming", str(tmp_path / "e"), "--perception", "radar"]) == 2
    assert "radar" in capsys.readouterr().err and not (tmp_path / "e").exists()


def test_cli_switches(tmp_path, capsys):
    write_set(generate("packaging", 12, 1), tmp_path / "demos")
    model = tmp_path / "m.yaml"
    assert main(["learn", str(tmp_path / "demos"), "--transitions", "INS", "-o", str(model)]) == 0
    assert main(["show", str(model)]) == 0
    assert "perception" in capsys.readouterr().out
    for extra in ([], ["--no-perception-model"]):
        assert main(["replay", str(model), str(tmp_path / "demos"), *extra]) == 0
        assert "reproduced 12/12" in capsys.readouterr().out
    assert main(["run", "packaging", "--model", str(model), "--quiet",
                 "--no-perception-model"]) == 0
    assert main(["experiments", "--quick", "--no-progress", "--profiles", "radar"]) == 2
    assert main(["experiments", "--quick", "--no-progress", "--repeats", "0"]) == 2


def test_ros_parameter_switches_the_perception_model_off():
    """`-p perception_model:=false` reaches the node's selector (built as the node builds it)."""
    from tcg_bt import SimClock, load_model
    from tcg_bt.bt.actions import SimExecutor
    from tcg_bt.ros.parameters import PARAMETERS
    from tcg_bt.ros.trees import build_tree, policy_of
    from pathlib import Path
    assert PARAMETERS["perception_model"][0] is True
    model = load_model(Path(__file__).resolve().parents[2] / "models" / "object_naming.yaml")
    clock = SimClock()
    on = policy_of(build_tree("tcg", model, clock, SimExecutor(clock))[1])
    off = policy_of(build_tree("tcg", model, clock, SimExecutor(clock), perception=False)[1])
    assert on.perception is not None and off.perception is None



def test_calibration_replaces_the_perception_model_learned_through_a_recogniser(tmp_path, capsys):
    from tcg_bt.perception import calibrate
    clean = generate("packaging", 12, 1)
    noise = PerceptionNoise(profile("vision"), random.Random(3), TRANSITIONS["packaging"])
    noisy = [corrupt_demonstration(d, noise)[0] for d in clean]
    through = learn(noisy, TRANSITIONS["packaging"])
    own = learn(clean, TRANSITIONS["packaging"]).perception.get("INS")
    assert through.perception.get("INS").minimum < own.minimum      # a fragment as the shortest
    model = calibrate(through, clean[:10])
    assert model.perception.calibrated == 10 and model.nodes == through.nodes
    assert model.perception.get("INS").gate > through.perception.get("INS").gate
    assert "calibrated on 10 clean demonstrations" in model.describe()
    assert loads(dumps(model)).perception == model.perception       # saved and loaded back
    assert "calibrated" not in to_dict(through)["perception"]       # other files unchanged
    # the command line: learn through the recogniser, calibrate on the clean files
    write_set(noisy, tmp_path / "noisy")
    write_set(clean[:10], tmp_path / "clean")
    out = tmp_path / "m.yaml"
    assert main(["learn", str(tmp_path / "noisy"), "--transitions", "INS", "--keep-statistics",
                 "--perception-from", str(tmp_path / "clean"), "-o", str(out)]) == 0
    cal = loads(out.read_text())
    assert cal.perception.calibrated == 10 and cal.perception == model.perception
    # an update without --perception-from says it drops the calibration; with it, keeps one
    write_set(noisy[:2], tmp_path / "more")
    capsys.readouterr()
    assert main(["learn", "--update", str(out), str(tmp_path / "more"), "-o",
                 str(tmp_path / "u.yaml")]) == 0
    assert "was calibrated on 10 clean demonstrations" in capsys.readouterr().err
    assert loads((tmp_path / "u.yaml").read_text()).perception.calibrated == 0
    assert main(["learn", "--update", str(out), str(tmp_path / "more"), "--perception-from",
                 str(tmp_path / "clean"), "-o", str(tmp_path / "v.yaml")]) == 0
    assert loads((tmp_path / "v.yaml").read_text()).perception.calibrated == 10


def test_calibration_errors_name_the_problem(tmp_path, capsys):
    write_set(generate("packaging", 4, 1), tmp_path / "demos")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.txt").write_text("PICK_0_s 0.0\nPICK_0_e zero\n")
    out = tmp_path / "m.yaml"
    assert main(["learn", str(tmp_path / "demos"), "--transitions", "INS", "--perception-from",
                 str(tmp_path / "bad"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "x.txt" in err and "line 2" in err and not out.exists()
    robot_only = generate("packaging", 2, 1)
    write_set([dataclasses.replace(d, actions=d.robot_actions) for d in robot_only],
              tmp_path / "silent")
    assert main(["learn", str(tmp_path / "demos"), "--transitions", "INS", "--perception-from",
                 str(tmp_path / "silent"), "-o", str(out)]) == 2
    assert "no responses" in capsys.readouterr().err and not out.exists()
    bad = to_dict(learn(generate("packaging", 4, 1), TRANSITIONS["packaging"]))
    bad["perception"]["calibrated"] = -1
    with pytest.raises(ModelError, match="calibrated"):
        from tcg_bt.model import from_dict
        from_dict(bad)


def test_many_durations_at_once_count_as_one_by_one():
    """`PerceptionCounts.add_durations` (how `tcg_bt.learning.plan_counting` hands a corpus's responses
    over) gives the counts, extremes and histogram of adding them one at a time, zero and
    sub-millisecond durations (the lowest bin) included."""
    from array import array

    from tcg_bt.perception import PerceptionCounts
    rng = random.Random(4)
    values = [0.0, 0.0, 0.0004, 0.001, 0.0011, 59.9] + [round(rng.uniform(0, 3), rng.choice([1, 3, 6]))
                                                           for _ in range(500)]
    at_once, one_by_one = PerceptionCounts(), PerceptionCounts()
    at_once.add_durations("CORRECT", array("d", values[:250]))
    at_once.add_durations("CORRECT", array("d", values[250:]))
    for v in values:
        one_by_one._duration("CORRECT", v)
    assert (at_once.n, at_once.lowest, at_once.highest, at_once.hist) == \
        (one_by_one.n, one_by_one.lowest, one_by_one.highest, one_by_one.hist)
    assert -1 in at_once.hist["CORRECT"]


def test_pieces_are_never_merged_across_the_start_of_a_robot_action():
    # an answer ends, the robot begins its next action at once, and the person answers again
    # within the merge distance: two responses (the second answers the new action), not one
    m = PerceptionModel({"X": LabelPerception(5, (1.0,) * 7, 0.1, gap=2.0)}, max_dropout=0.5)
    f = PerceptionFilter(m)
    f.report("X", 0.0, 1.0, None, 1, True)
    f.barrier = 1.1                                       # PolicySelector: an action began
    f.report("X", 1.3, 2.0, None, 2, True)
    assert len(f.responses) == 2 and f.merged == 0
    g = PerceptionFilter(m)                               # without it, one response
    g.report("X", 0.0, 1.0, None, 1, True)
    g.report("X", 1.3, 2.0, None, 2, True)
    assert len(g.responses) == 1 and g.merged == 1


def test_the_selector_sets_the_barrier_when_an_action_begins(naming):
    sel = after_command(naming)
    sel.observe(Observation("INCORRECT", 3.0, 3.6, id=1))
    d = decide(sel)
    assert d.action == "PROMPT" and sel.perception.barrier == d.time


def _demo(name, *acts):
    return Demonstration(name, [Action(lab, s, e, lab == "YES") for lab, s, e in acts])


def _set():
    """ASK, then PRAISE after a YES or REPEAT after silence. Some recordings have a 0.2 s
    YES fragment inside ASK that the teacher ignored (REPEAT followed); a few quick real
    answers begin inside ASK as well and were acted on (PRAISE)."""
    demos = []
    for i in range(10):      # answered after the question
        demos.append(_demo(f"a{i}", ("ASK", 0, 2), ("YES", 2.5, 3.5 + 0.05 * i), ("PRAISE", 4, 5)))
    for i in range(10):      # silence, a repeat, then the answer
        demos.append(_demo(f"b{i}", ("ASK", 0, 2), ("REPEAT", 5, 6), ("YES", 6.5, 7.5 + 0.05 * i),
                           ("PRAISE", 8, 9)))
    for i in range(5):       # a fragment inside ASK, ignored: the teacher repeats
        demos.append(_demo(f"c{i}", ("ASK", 0, 2), ("YES", 1.0, 1.2 + 0.01 * i),
                           ("REPEAT", 5, 6), ("YES", 6.5, 7.5), ("PRAISE", 8, 9)))
    for i in range(3):       # a quick real answer inside ASK, acted on
        demos.append(_demo(f"d{i}", ("ASK", 0, 2), ("YES", 0.5, 1.8), ("PRAISE", 2.5, 3.5)))
    return demos


def test_fragments_the_teacher_ignored_learn_a_floor_and_leave_the_tcg():
    demos = _set()
    naive = learn(demos, ["YES"], check=False)
    model = learn(demos, ["YES"], check=False, perceived=True)
    p = model.perception.get("YES")
    assert naive.perception.get("YES").floor == 0.0
    assert p.evidence[1] >= 5                       # the five fragments judged ignored
    assert 0.21 < p.floor < 1.0                     # above every fragment, below every answer
    assert p.gate == p.floor
    assert "5 ignored" in model.perception.describe() or "ignored" in model.perception.describe()
    # the TCG was counted from what the floor keeps: a YES inside ASK means PRAISE
    seqs = count(demos, ["YES"], 0.05, perceived=True)
    assert any(step[1] == "YES" and step[3] == "REPEAT" for seq in seqs.sequences for step in seq)
    from tcg_bt.learning import through_perception
    kept, floors = through_perception(seqs)
    assert not any(step[0] == "ASK" and step[1] == "YES" and step[3] == "REPEAT"
                   for seq in kept for step in seq)
    assert sum(kept.values()) == len(demos)


def test_without_fragments_nothing_changes():
    """A clean set: no detection is ignored, no floor, the model of plain learning."""
    demos = [d for d in _set() if not d.name.startswith("c")]
    plain = learn(demos, ["YES"], check=False)
    perceived = learn(demos, ["YES"], check=False, perceived=True)
    assert perceived.perception.get("YES").floor == 0.0
    assert [g.tables[0].counts for g in plain.groups] == [g.tables[0].counts for g in perceived.groups]
    assert plain.nodes == perceived.nodes


def test_one_model_from_files_in_any_order_and_by_update():
    demos = _set()
    one = dumps(learn(demos, ["YES"], check=False, perceived=True, keep_statistics=True))
    rng = random.Random(3)
    for _ in range(3):
        shuffled = demos[:]
        rng.shuffle(shuffled)
        assert dumps(learn(shuffled, ["YES"], check=False, perceived=True,
                           keep_statistics=True)) == one
        cut = rng.randrange(1, len(demos))
        first = learn(shuffled[:cut], ["YES"], check=False, perceived=True, keep_statistics=True)
        assert dumps(update(first, shuffled[cut:], ["YES"], check=False)) == one


def test_clean_recordings_weigh_more_and_pool_across_labels():
    clean = PerceptionCounts()
    clean.add_durations("A", [1.0] * 25)
    clean.add_durations("B", [0.3] * 2)
    ev = clean_evidence(clean, ["A", "B", "C"])
    b1, b3 = PerceptionCounts()._bin(1.0), PerceptionCounts()._bin(0.3)
    assert ev["A"] == {b1: 25 * CLEAN_WEIGHT}            # enough of its own: not pooled
    assert ev["B"] == {b3: 2 * CLEAN_WEIGHT, b1: 25}      # few: the others' at weight 1
    assert ev["C"] == {b1: 25, b3: 2}                     # none: the pooled durations
    # a floor the noisy recordings alone would set is vetoed by clean responses below it
    ignored = {b3: 4}
    assert fragment_floor({b1: 10}, ignored) is not None
    assert fragment_floor({b1: 10, **{b3: 2 * CLEAN_WEIGHT}}, ignored) is None


def test_fragment_floor_lies_between_the_dropped_and_the_kept():
    lo, hi = 10, 30
    floor = fragment_floor({hi: 10, hi + 2: 5}, {lo: 4, lo - 1: 1})
    assert floor == (lo + 1 + hi) // 2
    assert bin_edge(lo + 1) <= bin_edge(floor) <= bin_edge(hi)
    assert fragment_floor({hi: 10}, {lo: 2}) is None      # too few ignored
    assert fragment_floor({lo: 10}, {lo: 4}) is None      # dropping costs more than it saves


def test_onset_against_the_robot_action_has_its_own_floor():
    """The fragments all begin inside ASK: the floor of detections begun during the robot
    action is learned from them; detections begun after it keep the label's floor."""
    model = learn(_set(), ["YES"], check=False, perceived=True)
    p = model.perception.get("YES")
    during, after = p.onset_floors
    assert 0.21 < during < 1.0 and after == 0.0
    assert p.onset_floor(True) == during and p.onset_floor(False) == p.floor
    assert p.required(None, True) == max(during, p._plain_gate)
    assert p.required() == p.gate                    # the filter's call, as before
    assert "begun during it" in model.perception.describe()
    from tcg_bt.model import loads
    again = loads(dumps(model)).perception.get("YES")
    assert again.onset_floors == p.onset_floors and again.floor == p.floor


def test_a_relabelled_response_is_counted_as_the_teacher_took_it():
    """Perception heard NO where the teacher evidently heard YES (the teacher praised, as
    after every YES and never after a NO): the TCG counts those decisions as YES."""
    demos = []
    for i in range(10):
        demos.append(Demonstration(f"y{i}", [Action("ASK", 0, 2), Action("YES", 2.5, 3.5, True),
                                             Action("PRAISE", 4, 5)]))
        demos.append(Demonstration(f"n{i}", [Action("ASK", 0, 2), Action("NO", 2.5, 3.5, True),
                                             Action("REPEAT", 4, 5), Action("YES", 5.5, 6.5, True),
                                             Action("PRAISE", 7, 8)]))
    for i in range(2):       # confusions
        demos.append(Demonstration(f"c{i}", [Action("ASK", 0, 2), Action("NO", 2.5, 3.5, True),
                                             Action("PRAISE", 4, 5)]))
    from tcg_bt.learning import through_perception
    plain = count(demos, ["YES", "NO"], 0.05)
    assert any(("ASK", "NO", r, "PRAISE") in seq for seq in plain.sequences
               for r in ("bi", "mi"))
    stats = count(demos, ["YES", "NO"], 0.05, perceived=True)
    groups = {label: 0 for label in ("ASK", "PRAISE", "REPEAT")}
    kept, _ = through_perception(stats, groups)
    assert not any(step[:2] == ("ASK", "NO") and step[3] == "PRAISE" for seq in kept for step in seq)
    assert sum(n for seq, n in kept.items() for step in seq
               if step[:2] == ("ASK", "YES") and step[3] == "PRAISE") == 12


def test_cli_learn_perceived_with_clean_recordings_and_update(tmp_path):
    """`tcg-bt learn --perceived` (with --perception-from weighed in, --keep-statistics,
    --update of it) and `experiments --train-noise` refusing an unknown noise."""
    from tcg_bt.programs.cli import main
    from tcg_bt.model import load
    from sim_humans.operator import write_set as write_demonstrations
    demos = _set()
    a, b, clean = tmp_path / "a", tmp_path / "b", tmp_path / "clean"
    write_demonstrations(demos[::2], a, transitions={"YES"})
    write_demonstrations(demos[1::2], b, transitions={"YES"})
    write_demonstrations([d for d in demos if d.name.startswith("a")], clean, transitions={"YES"})
    out, up = tmp_path / "m.json", tmp_path / "u.json"
    assert main(["learn", str(a), str(b), "--transitions", "YES", "--perceived",
                 "--perception-from", str(clean), "--keep-statistics", "-o", str(out)]) == 0
    m = load(out)
    assert m.perception.get("YES").floor > 0 and m.statistics.get("clean") is not None
    assert main(["learn", str(a), "--transitions", "YES", "--perceived", "--keep-statistics",
                 "-o", str(tmp_path / "half.json")]) == 0
    assert main(["learn", str(b), "--update", str(tmp_path / "half.json"), "-o", str(up)]) == 0
    both = learn(demos, ["YES"], check=False, perceived=True, keep_statistics=True)
    assert load(up).perception == both.perception
    assert main(["experiments", "--quick", "--train-noise", "nope"]) == 2


def test_a_clean_simulated_set_learns_the_same_tcg_through_perception():
    """Noise-free recordings: nothing dropped, nothing repaired, the same decisions."""
    from sim_humans import TRANSITIONS, generate
    for task in ("object_naming", "packaging", "handover"):
        demos = generate(task, 30, 7)
        plain = learn(demos, TRANSITIONS[task], check=False)
        perceived = learn(demos, TRANSITIONS[task], check=False, perceived=True)
        assert [(g.features, g.tables) for g in plain.groups] == \
            [(g.features, g.tables) for g in perceived.groups], task
        assert plain.nodes == perceived.nodes and plain.edges == perceived.edges, task
        assert all(p.floor == 0.0 for p in perceived.perception.labels.values()), task


def test_a_malformed_turns_block_is_refused_naming_its_field():
    import copy
    import dataclasses
    import pytest
    from tcg_bt.errors import ModelError
    model = learn(_set(), ["YES"], check=False, perceived=True, keep_statistics=True)
    for edit, field in ((lambda t: t[0].__setitem__(0, 0), "statistics.turns[0]"),
                        (lambda t: t[0][1][0].__setitem__(0, "NOPE"), "statistics.turns[0]"),
                        (lambda t: t.pop(), "statistics.turns")):
        stats = copy.deepcopy(model.statistics)
        edit(stats["turns"])
        with pytest.raises(ModelError) as err:
            update(dataclasses.replace(model, statistics=stats), [], ["YES"], check=False)
        assert err.value.field == field


def _timed_set(fragment_wait: float = 3.0):
    """ASK, then REPEAT after a NO or after silence, PRAISE after a YES: the teacher answers
    a response 0.5 s after it ended and silence 3 s after ASK ended. Six recordings have a
    0.2 s NO fragment inside ASK before a silence: the next action says nothing of it (REPEAT
    follows a NO as it follows silence), the teacher's timing does (REPEAT came
    `fragment_wait` after ASK ended, as after silence)."""
    def demo(name, *acts):
        return Demonstration(name, [Action(lab, s, e, lab in ("YES", "NO")) for lab, s, e in acts])
    demos = []
    for i in range(8):
        demos.append(demo(f"y{i}", ("ASK", 0, 2), ("YES", 2.5, 3.4 + 0.05 * i), ("PRAISE", 3.9 + 0.05 * i, 5)))
        demos.append(demo(f"n{i}", ("ASK", 0, 2), ("NO", 2.5, 3.3 + 0.05 * i), ("REPEAT", 3.8 + 0.05 * i, 5),
                          ("YES", 5.5, 6.5), ("PRAISE", 7, 8)))
        demos.append(demo(f"s{i}", ("ASK", 0, 2), ("REPEAT", 5, 6), ("YES", 6.5, 7.4 + 0.05 * i),
                          ("PRAISE", 7.9 + 0.05 * i, 9)))
    for i in range(6):
        demos.append(demo(f"f{i}", ("ASK", 0, 2), ("NO", 1.0, 1.2 + 0.01 * i),
                          ("REPEAT", 2 + fragment_wait, 3 + fragment_wait), ("YES", 5.5 + fragment_wait, 6.5 + fragment_wait),
                          ("PRAISE", 7 + fragment_wait, 8 + fragment_wait)))
    return demos


def test_a_fragment_the_teacher_waited_past_as_after_silence_is_judged_ignored():
    """Issue 21: what the teacher did next cannot tell a NO fragment from silence (both lead
    to REPEAT), when the teacher did it can: REPEAT came as long after ASK as after silence,
    not half a second after the NO. The fragments set a floor between them and the NOs."""
    model = learn(_timed_set(), ["YES", "NO"], check=False, perceived=True)
    p = model.perception.get("NO")
    assert p.evidence[1] >= 6                       # the six fragments, ignored
    assert p.evidence[0] >= 8                       # the real NOs, acted on by their timing
    assert 0.21 < p.floor < 0.8
    # answered as quickly as a real NO, the same detections tell nothing: no floor
    quick = learn(_timed_set(fragment_wait=0.3), ["YES", "NO"], check=False, perceived=True)
    assert quick.perception.get("NO").floor == 0.0
    # without the timing (statistics kept before it was counted), no floor either
    from tcg_bt.learning.perceived import _judged, _keeper
    stats = count(_timed_set(), ["YES", "NO"], 0.05, perceived=True)
    untimed = {tuple((a, nxt, pre, tuple(c[:4] for c in cands)) for a, nxt, pre, cands in seq): n
               for seq, n in stats.turns.items()}
    acted, ignored = _judged(untimed, _keeper({}))
    assert sum(ignored["NO"].values()) == 0


def test_the_timing_is_kept_and_merges_in_any_order():
    demos = _timed_set()
    one = dumps(learn(demos, ["YES", "NO"], check=False, perceived=True, keep_statistics=True))
    rng = random.Random(5)
    for _ in range(2):
        shuffled = demos[:]
        rng.shuffle(shuffled)
        cut = rng.randrange(1, len(demos))
        first = learn(shuffled[:cut], ["YES", "NO"], check=False, perceived=True, keep_statistics=True)
        assert dumps(update(first, shuffled[cut:], ["YES", "NO"], check=False)) == one
    # statistics kept before the timing was counted (four fields a detection) still load
    import copy
    model = loads(one)
    old = copy.deepcopy(model.statistics)
    for _, seq in old["turns"]:
        for turn in seq:
            turn[3] = [c[:4] for c in turn[3]]
            if turn[2] is not None:
                turn[2] = turn[2][:4]
    again = update(dataclasses.replace(model, statistics=old), [], ["YES", "NO"], check=False)
    assert again.perception.get("NO").floor == 0.0      # no timing: the fragments tell nothing
