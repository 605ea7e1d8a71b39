import pytest

from tcg_bt.demonstrations import format_yaml, parse_yaml
from tcg_bt.errors import InputError


YAML = """\
format: tcg-bt-demos/1
transitions: [CORRECT, INCORRECT]
demonstrations:
  - name: a
    actions:
      - [COMMAND, 0.0, 2.0]
      - {label: CORRECT, start: 2.5, end: 3.0}
      - [REWARD, 3.6, 5.0]
  - name: b
    actions:
      - [COMMAND, 0.0, 2.0]
      - [PROMPT, 5.2, 8.0]
      - [CORRECT, 8.5, 9.0]
      - [REWARD, 9.6, 11.0]
"""


def test_parse_yaml_several_demonstrations():
    demos, trans = parse_yaml(YAML, "d.yaml")
    assert trans == {"CORRECT", "INCORRECT"}
    assert [d.name for d in demos] == ["a", "b"]
    assert demos[1].actions[2].transition
    again, _ = parse_yaml(format_yaml(demos, trans), "d.yaml")
    assert [d.actions for d in again] == [d.actions for d in demos]


@pytest.mark.parametrize("text,line,field,message", [
    ("format: other/9\ndemonstrations: []\n", 1, "format", "unknown format"),
    ("demonstrations:\n  - name: a\n    actions:\n      - [COMMAND, x, 2]\n", 4,
     "demonstrations[0].actions[0].start", "cannot read time"),
    ("demonstrations:\n  - name: a\n    actions:\n      - [COMMAND, 3, 2]\n", 4,
     "demonstrations[0].actions[0].end", "before it starts"),
    ("demonstrations:\n  - name: a\n    actions:\n      - {label: COMMAND, start: 1}\n", 4,
     "demonstrations[0].actions[0]", "missing end"),
    ("demonstrations: [\n", 2, None, "not valid YAML"),
    ("transitions: [X]\n", 1, "demonstrations", "missing 'demonstrations'"),
    ("demonstrations:\n  - name: a\n    actions:\n      - [COMMAND, .nan, 2]\n", 4,
     "demonstrations[0].actions[0].start", "finite"),
])
def test_bad_yaml(text, line, field, message):
    with pytest.raises(InputError) as err:
        parse_yaml(text, "bad.yaml")
    assert (err.value.line, err.value.field) == (line, field)
    assert message in str(err.value)


@pytest.mark.parametrize("text,line,field,message", [
    # the line of the value at fault, not of its action
    ("demonstrations:\n  - name: a\n    actions:\n      - label: A\n        start: 0\n        end: [1]\n",
     6, "demonstrations[0].actions[0].end", "cannot read time: expected a number, got a list"),
    ("demonstrations:\n  - name: a\n    actions:\n      - - A\n        - 0\n        - 9999999999999999\n",
     6, "demonstrations[0].actions[0].end", "cannot read time: integer of 16 digits (at most 15)"),
    # a tag whose constructor refuses the text: an error, never a traceback
    ("demonstrations:\n  - name: a\n    actions:\n      - [A, !!int ero, 2.0]\n", 4,
     "demonstrations[0].actions[0].start", "cannot read 'ero' as int"),
    ("demonstrations:\n  - name: a\n    actions:\n      - [A, !!float , 2.0]\n", 4,
     "demonstrations[0].actions[0].start", "cannot read '' as float"),
    ("demonstrations:\n  - 5\n", 2, "demonstrations[0]", "each demonstration must be a mapping"),
    ("demonstrations:\n  - name: a\n    actions: 5\n", 2, "demonstrations[0].actions", "missing list 'actions'"),
    ("transitions: {X: 1}\ndemonstrations: []\n", 1, "transitions", "must be a list of labels"),
    ("- a\n", 1, None, "expected a mapping with 'demonstrations'"),
])
def test_bad_yaml_names_the_value_at_fault(text, line, field, message):
    with pytest.raises(InputError) as err:
        parse_yaml(text, "bad.yaml")
    assert (err.value.line, err.value.field) == (line, field)
    assert message in str(err.value)


def test_yaml_demonstrations_read_as_written():
    """Labels and names are the text as written (`1`, `null`, `yes` are labels); times are
    YAML's numbers or text float() reads; aliases of actions and of action lists are followed."""
    demos, trans = parse_yaml(
        "transitions: [X, &t Y]\ndemonstrations:\n"
        "  - name: 1\n    actions: &acts\n      - &one [null, 0x10, 17]\n      - [yes, 1_7, '18.5']\n"
        "  - name: b\n    actions: *acts\n"
        "  - name: c\n    actions: [*one, [*t, 17, 18], {label: '01', start: !!float 19, end: 20}]\n",
        "d.yaml")
    assert trans == {"X", "Y"}
    assert [d.name for d in demos] == ["1", "b", "c"]
    assert [(a.label, a.start, a.end, a.transition, a.index) for a in demos[0].actions] == [
        ("null", 16.0, 17.0, False, 0), ("yes", 17.0, 18.5, False, 0)]
    assert demos[1].actions == demos[0].actions
    assert [(a.label, a.start, a.transition) for a in demos[2].actions] == [
        ("null", 16.0, False), ("Y", 17.0, True), ("01", 19.0, False)]
