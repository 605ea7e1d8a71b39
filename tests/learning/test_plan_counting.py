"""Counting a stream per plan (`tcg_bt.learning.plan_counting`) gives exactly what counting a
demonstration at a time gives: statistics, checker findings, models."""
import random
import warnings

import pytest

from tcg_bt.checks import Checker
from tcg_bt.learning.plan_counting import count_stream, fast
from tcg_bt.demonstrations import Action, Demonstration, format_text, iter_demonstrations
from tcg_bt.learning import checked, learn
from tcg_bt.model import dumps
from tcg_bt.learning.statistics import count

ROBOT = ["COMMAND", "PROMPT", "REWARD", "ABORT"]
HUMAN = ["CORRECT", "INCORRECT"]


def _demo(rng: random.Random, name: str, steps: tuple[int, int] = (1, 7)) -> Demonstration:
    """A session with what makes counting unusual now and then: robot actions that overlap,
    responses of one label close enough to merge, equal start times, no response at all."""
    t, actions = 0.0, []
    for _ in range(rng.randint(*steps)):
        label = rng.choice(ROBOT)
        dur = rng.choice([0.5, 1.0, round(rng.uniform(0.1, 3), 3)])
        actions.append(Action(label, t, round(t + dur, 3)))
        for _ in range(rng.choice([0, 0, 1, 1, 2])):
            s = round(t + rng.uniform(-0.1, dur + 1.5), 3)
            if rng.random() < 0.1:
                s = t                        # a tie with the robot action's start
            actions.append(Action(rng.choice(HUMAN), s, round(s + rng.uniform(0.0, 1.2), 3), True))
        t = round(t + dur + rng.choice([0.0, 0.3, 0.6, round(rng.uniform(-0.4, 2.0), 3)]), 3)
    return Demonstration(name, actions)


def _write(tmp_path, rng: random.Random, n: int):
    for i in range(n):
        text = format_text(_demo(rng, f"d{i:03d}"))
        if rng.random() < 0.1:               # lines out of time order
            lines = text.splitlines()
            rng.shuffle(lines)
            text = "\n".join(lines) + "\n"
        (tmp_path / f"d{i:03d}.txt").write_text(text)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("relations,check", [("allen", True), ("point", True), ("allen", False)])
def test_counting_per_plan_is_counting_one_at_a_time(tmp_path, seed, relations, check):
    rng = random.Random(seed)
    _write(tmp_path, rng, rng.choice([5, 40, 120]))
    trans = HUMAN
    stream = iter_demonstrations([tmp_path], trans)
    assert fast(stream, stream.transitions)
    c1 = Checker(stream.transitions, 0.05) if check else None
    c2 = Checker(stream.transitions, 0.05) if check else None
    planned = count_stream(stream, stream.transitions, 0.05, relations, checker=c1)
    one = count(checked(list(stream), c2), stream.transitions, 0.05, relations)
    assert planned.to_dict() == one.to_dict()
    assert planned.longest_response == one.longest_response
    if check:
        assert [str(f) for f in c1.findings()] == [str(f) for f in c2.findings()]


def _distinct(demo: Demonstration, apart: bool) -> Demonstration:
    """`demo` without the actions that begin with an earlier one (a file counted per plan has
    distinct starts); `apart`: its robot actions moved apart, so that none overlaps."""
    actions, seen, shift = [], set(), 0.0
    for a in sorted(demo.actions, key=lambda a: a.start):
        if apart and not a.transition:
            shift += 1.0
        if a.start + shift not in seen:
            seen.add(a.start + shift)
            actions.append(Action(a.label, a.start + shift, a.end + shift, a.transition))
    return Demonstration(demo.name, actions)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("big_text,check", [(False, True), (True, True), (False, False)])
def test_long_files_count_as_one_at_a_time(tmp_path, monkeypatch, seed, big_text, check):
    """issue 23: files of more than `text_format.LONG` actions (their times in arrays, their
    columns made when used, read token by token with `big_text`) count alike; two of them
    share a plan (the same lines, the times shifted)."""
    from tcg_bt.demonstrations import text_format as tf
    if big_text:
        monkeypatch.setattr(tf, "BIG_TEXT", 0)
    rng = random.Random(seed)
    demos = [_distinct(_demo(rng, f"d{i}", (150, 220)), rng.random() < 0.5) for i in range(4)]
    demos.append(Demonstration("again", [Action(a.label, a.start + 1000, a.end + 1000, a.transition)
                                         for a in demos[0].actions]))
    for d in demos:
        (tmp_path / f"{d.name}.txt").write_text(format_text(d))
    stream = iter_demonstrations([tmp_path], HUMAN)
    assert max(len(d.actions) for d in stream) > tf.LONG
    c1 = Checker(stream.transitions, 0.05) if check else None
    c2 = Checker(stream.transitions, 0.05) if check else None
    planned = count_stream(stream, stream.transitions, 0.05, checker=c1)
    one = count(checked(list(stream), c2), stream.transitions, 0.05)
    assert planned.to_dict() == one.to_dict()
    assert planned.longest_response == one.longest_response
    if check:
        assert [str(f) for f in c1.findings()] == [str(f) for f in c2.findings()]


def test_learning_from_a_stream_is_learning_from_its_list(tmp_path):
    rng = random.Random(99)
    _write(tmp_path, rng, 200)
    stream = iter_demonstrations([tmp_path], HUMAN)
    demos = list(stream)
    for options in ({}, {"relations": "point"}, {"keep_statistics": True}, {"tolerance": 0.0}):
        with warnings.catch_warnings(record=True) as w1:
            warnings.simplefilter("always")
            a = dumps(learn(stream, stream.transitions, **options))
        with warnings.catch_warnings(record=True) as w2:
            warnings.simplefilter("always")
            b = dumps(learn(demos, stream.transitions, **options))
        assert a == b
        assert [str(w.message) for w in w1] == [str(w.message) for w in w2]


def test_files_parsed_on_two_processes_count_alike(tmp_path):
    """`--jobs`: the workers send planned files as keys and times; the model is the same."""
    from tcg_bt.demonstrations.parallel import learn_parallel
    rng = random.Random(5)
    _write(tmp_path, rng, 150)
    stream = iter_demonstrations([tmp_path], HUMAN)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        one = dumps(learn(stream, stream.transitions, keep_statistics=True))
        two = dumps(learn_parallel([tmp_path], HUMAN, jobs=2, keep_statistics=True))
    assert one == two


@pytest.mark.parametrize("tolerance", [0.0, 0.05, 0.4])
def test_files_of_one_plan_decided_once_only_when_their_times_are_spaced(tmp_path, tolerance):
    """Files of one plan whose times are spaced (more than the tolerance apart, in the order
    of their lines) decide alike and are decided once; the others, whose times come within
    the tolerance of each other somewhere, are decided one by one. Both count as one at a
    time: here every file has one plan, and its times move near to each other or apart."""
    rng = random.Random(int(tolerance * 100))
    base = [("COMMAND", 0.0, 2.0, False), ("CORRECT", 2.5, 3.1, True), ("PROMPT", 3.5, 5.0, False),
            ("INCORRECT", 4.6, 5.4, True), ("REWARD", 6.0, 7.0, False)]
    for i in range(120):
        actions = []
        for label, s, e, tr in base:
            # each end point moves a little, so some come within the tolerance of another
            shift = rng.choice([0.0, 0.0, rng.uniform(-0.5, 0.5)])
            actions.append(Action(label, round(s + shift, 3), round(e + shift, 3), tr))
        demo = Demonstration(f"d{i:03d}", actions)
        (tmp_path / f"d{i:03d}.txt").write_text(format_text(demo))
    stream = iter_demonstrations([tmp_path], HUMAN)
    c1, c2 = Checker(stream.transitions, tolerance), Checker(stream.transitions, tolerance)
    planned = count_stream(stream, stream.transitions, tolerance, checker=c1)
    one = count(checked(list(stream), c2), stream.transitions, tolerance)
    assert planned.to_dict() == one.to_dict()
    assert [str(f) for f in c1.findings()] == [str(f) for f in c2.findings()]
    assert len(one.sequences) > 3           # the files decide in several ways
