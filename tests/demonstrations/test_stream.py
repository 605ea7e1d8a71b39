"""`iter_demonstrations` yields what `read_demonstrations` returns, and fails where and how it fails."""
from pathlib import Path

import pytest

from tcg_bt.demonstrations import iter_demonstrations, read_demonstrations
from tcg_bt.errors import InputError
from tcg_bt.learning import learn
from tcg_bt.model import dumps
from tests.demonstrations.test_text_format import GOOD

DATA = Path(__file__).resolve().parents[2] / "tcg_bt" / "data"
MALFORMED = Path(__file__).resolve().parents[1] / "acceptance" / "malformed"
T = ("CORRECT", "INCORRECT")

TEXT = "COMMAND_0_s 0\nCOMMAND_0_e 2\nCORRECT_0_s 2.5\nCORRECT_0_e 3\nREWARD_0_s 3.6\nREWARD_0_e 5\n"
YAML_A = """\
format: tcg-bt-demos/1
demonstrations:
  - name: y
    actions:
      - [COMMAND, 0.0, 2.0]
      - [INCORRECT, 2.5, 3.0]
      - [PROMPT, 3.6, 5.0]
      - [CORRECT, 5.5, 6.0]
      - [REWARD, 6.5, 8.0]
"""
YAML_B = """\
format: tcg-bt-demos/1
transitions: [CORRECT, INCORRECT]
demonstrations:
  - name: b
    actions:
      - [COMMAND, 0.0, 2.0]
      - [INCORRECT, 2.5, 3.0]
      - [PROMPT, 3.6, 5.0]
      - [CORRECT, 5.5, 6.0]
      - [REWARD, 6.6, 8.0]
"""


def _as_data(demos):
    return [(d.name, d.source, d.actions) for d in demos]


def _outcome(paths, transitions):
    """What each reader gives: the demonstrations and transitions, or the error."""
    try:
        demos, trans = read_demonstrations(paths, transitions)
        listed = ("ok", _as_data(demos), trans)
    except InputError as exc:
        listed = ("error", str(exc), (exc.path, exc.line, exc.field))
    try:
        stream = iter_demonstrations(paths, transitions)
        streamed = ("ok", _as_data(stream), stream.transitions)
    except InputError as exc:
        streamed = ("error", str(exc), (exc.path, exc.line, exc.field))
    return listed, streamed


def _mixed(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "s.txt").write_text(TEXT)
    (tmp_path / "b" / "s.txt").write_text(TEXT)          # same name, another file: renamed
    (tmp_path / "a" / "one.yaml").write_text(YAML_A)     # its transitions come from b.yaml
    (tmp_path / "b" / "two.yaml").write_text(YAML_B)
    return tmp_path


def test_same_demonstrations_as_the_list_reader(tmp_path):
    root = _mixed(tmp_path)
    for paths, trans in [([DATA / "object_naming" / "train"], T),
                         ([DATA / "packaging" / "train"], ("INS",)),
                         ([root], ()),
                         ([root / "a" / "one.yaml", root / "b"], ()),
                         ([root / "b" / "two.yaml"], ()),                      # one YAML file
                         ([root / "a" / "s.txt", root / "a" / "s.txt"], ("CORRECT",)),  # a file twice
                         ([root / "a" / "s.txt", root / "a"], ("CORRECT",)),
                         ([root / "b"], ("CORECT",))]:                       # declared, never occurs
        listed, streamed = _outcome(paths, trans)
        assert listed[0] == "ok" and streamed == listed
    names = [d.name for d in iter_demonstrations([root])]
    assert sorted(names) == sorted(["y", "b", "s", f"s@{root / 'b' / 's.txt'}"])


def test_clashing_names_are_renamed_as_by_the_list_reader(tmp_path, monkeypatch):
    """Names clash between YAML and text, between folders, and with a name already renamed."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    (tmp_path / "y.yaml").write_text(YAML_B.replace("name: b", "name: s"))
    (tmp_path / "s.txt").write_text(TEXT)                   # clashes with the YAML 's'
    (tmp_path / "d" / "s.txt").write_text(TEXT)
    (tmp_path / "d" / "s@s.txt.txt").write_text(TEXT)       # stem 's@s.txt', the renamed name of s.txt
    (tmp_path / "t.txt").write_text(TEXT)
    for paths in (["y.yaml", "s.txt", "d"], ["s.txt", "d", "y.yaml", "t.txt"], ["d", "s.txt"]):
        listed, streamed = _outcome(paths, ())
        assert listed[0] == "ok" and streamed == listed, paths
    names = sorted(name for name, _, _ in _outcome(["y.yaml", "s.txt", "d"], ())[1][1])
    assert names == ["s", "s@d/s.txt", "s@s.txt", "s@s.txt@d/s@s.txt.txt"]


def test_a_stream_can_be_read_twice_and_interns_labels():
    stream = iter_demonstrations([DATA / "object_naming" / "train"], T)
    first, second = list(stream), list(stream)
    assert _as_data(first) == _as_data(second) and len(first) == 123
    labels = [a.label for d in first for a in d.actions if a.label == "PROMPT"]
    assert len(labels) > 100 and all(x is labels[0] for x in labels)


def test_learning_from_the_stream_gives_the_same_model():
    paths = [DATA / "object_naming" / "train"]
    stream = iter_demonstrations(paths, T)
    assert dumps(learn(stream, stream.transitions)) == dumps(learn(*read_demonstrations(paths, T)))


@pytest.mark.parametrize("name", sorted(p.name for p in MALFORMED.iterdir()
                                        if p.name.startswith(("text_", "yaml_"))))
def test_same_error_for_every_malformed_file(tmp_path, name):
    good = tmp_path / "good"
    good.mkdir()
    (good / "g.txt").write_text(TEXT)
    for paths in ([MALFORMED / name], [good, MALFORMED / name], [MALFORMED / name, good]):
        listed, streamed = _outcome(paths, T)
        assert listed[0] == "error" and streamed == listed


def test_same_error_for_the_checks_on_the_whole_set(tmp_path):
    root = _mixed(tmp_path)
    (tmp_path / "end.txt").write_text(TEXT.replace("REWARD", "END"))   # a reserved robot label, late
    cases = [([root / "b"], ("CORRECT", "TIMEOUT")),              # a reserved transition label
             ([root / "b", tmp_path / "end.txt"], ()),
             ([tmp_path / "end.txt", root / "b" / "two.yaml"], ("TIMEOUT",)),   # the first of the two
             ([], T),                                         # nothing given
             ([root / "nope"], T),
             ([tmp_path / "empty"], T)]
    (tmp_path / "empty").mkdir()
    for paths, trans in cases:
        listed, streamed = _outcome(paths, trans)
        assert listed[0] == "error" and streamed == listed, paths
    # a YAML demonstration left without robot actions by another file's transitions
    (tmp_path / "c.yaml").write_text(YAML_A.replace("COMMAND", "X").replace("PROMPT", "Y")
                                     .replace("REWARD", "Z"))
    (tmp_path / "d.yaml").write_text(YAML_B.replace("[CORRECT, INCORRECT]", "[CORRECT, INCORRECT, X, Y, Z]"))
    listed, streamed = _outcome([tmp_path / "c.yaml", tmp_path / "d.yaml"], ())
    assert listed[0] == "error" and "no non-transition" in listed[1] and streamed == listed
    # ... and a file's own error still comes before that check, as in the list reader
    (tmp_path / "z.txt").write_text("COMMAND_0_s 0\n")
    listed, streamed = _outcome([tmp_path / "c.yaml", tmp_path / "d.yaml", tmp_path / "z.txt"], ())
    assert listed[0] == "error" and "has no end" in listed[1] and streamed == listed


def test_cli_learns_from_the_stream_and_a_late_bad_file_writes_nothing(tmp_path, capsys):
    from tcg_bt.programs.cli import main
    good = tmp_path / "good"
    good.mkdir()
    for i in range(5):
        (good / f"g{i}.txt").write_text(TEXT)
    out = tmp_path / "m.yaml"
    assert main(["learn", str(good), "--transitions", "CORRECT", "-o", str(out)]) == 0
    assert "from 5 demonstrations" in capsys.readouterr().err and out.exists()
    out.unlink()
    (good / "zz.txt").write_text("COMMAND_0_s 0\n")          # read after the others were counted
    for jobs in ("1", "2"):
        assert main(["learn", str(good), "--transitions", "CORRECT", "-o", str(out), "--jobs", jobs]) == 2
        assert "zz.txt" in capsys.readouterr().err and not out.exists()


def test_transition_label_that_never_occurs(tmp_path):
    """Reading accepts it (a single held-out file need not have every answer); learning warns."""
    (tmp_path / "s.txt").write_text(GOOD)
    demos, trans = read_demonstrations([tmp_path], ["CORECT", "INCORRECT"])
    assert trans == {"CORECT", "INCORRECT"} and len(demos) == 1
    from tcg_bt import learn
    from tcg_bt.checks import LearningWarning
    with pytest.warns(LearningWarning, match="'CORECT' is declared but never occurs"):
        learn(demos, trans)


def test_folder_and_missing_path(tmp_path):
    with pytest.raises(InputError, match="no demonstration files"):
        read_demonstrations([tmp_path], [])
    with pytest.raises(InputError, match="no such file"):
        read_demonstrations([tmp_path / "nope"], [])


def test_a_long_text_file_is_planned_token_by_token_alike(monkeypatch):
    """issue 23: a file longer than `BIG_TEXT` is planned without a list of its tokens; the
    plan, the times and every refusal are those of the short way."""
    import random
    from tcg_bt.demonstrations import text_format as tf
    rng = random.Random(4)
    good = "".join(f"A{i % 7}_{i // 7}_s {2 * i}.0\nA{i % 7}_{i // 7}_e {2 * i + 1.5}\n" for i in range(60))
    lines = good.splitlines()
    shuffled = lines[:]
    rng.shuffle(shuffled)
    texts = [good, "\n".join(shuffled), "\n".join(lines[:-1]), "\n".join(lines + lines[:2]),
             "\n".join(lines[1:] + lines[:1]), good.replace("A3_0_e 7.5", "A3_0_e 1.0"),
             good.replace("A3_0_e 7.5", "A3_0_e nan"), good.replace("A3_0_e 7.5", "A3_0_x 7.5"),
             good.replace("A3_0_e 7.5", "A3_0_e seven"), good.replace("A3_0_e 7.5", "A3_0_e 7.5 8"),
             good.replace("A3_0_e 7.5", "A3_0_e 1e13"), good.replace("A3_0_s", "A3_0003_s"),
             good.replace("A3_0_e 7.5", "A3_1_e 7.5"), "", "  \n", good.replace("A3_0_e", "A3_0_s")]

    def planned(text):
        found = tf.plan_text(text)
        if found is None:
            return None
        plan, starts, ends = found
        n = range(2 * len(plan.labels))
        # (a long file's are arrays, a short one's tuples: the same values)
        return plan.labels, tuple(plan.indices), tuple(starts), tuple(ends), \
            tuple(plan.starts(n)), tuple(plan.ends(n)), tf.plan_of(plan.keys).labels
    longer = "".join(f"A{i % 7}_{i // 7}_s {2 * i}.0\nA{i % 7}_{i // 7}_e {2 * i + 1.5}\n"
                     for i in range(tf.LONG + 5))      # more actions than `LONG`: arrays
    texts += [longer, longer.replace("A3_1_e", "A3_1_s")]
    for text in texts:
        short = planned(text)
        monkeypatch.setattr(tf, "BIG_TEXT", 0)
        tf._plans.clear()
        assert planned(text) == short, text[:80]
        monkeypatch.setattr(tf, "BIG_TEXT", 1 << 20)
    assert planned(good) is not None and planned("\n".join(shuffled)) is not None
    assert planned(longer) is not None
