"""The corpus of malformed inputs (tests/malformed/): each gives its exact error, exit 2, no output."""
from pathlib import Path

import pytest

from tcg_bt.cli import main

HERE = Path(__file__).parent / "malformed"
T = "CORRECT,INCORRECT"

# file, what the message must say (besides the file name): the line or field, and what is wrong
DEMO_CASES = [
    ("text_missing_time.txt", ["line 2", "expected 'LABEL_k_s TIME'"]),
    ("text_bad_time.txt", ["line 2", "field 'time'", "cannot read time 'two'"]),
    ("text_no_index.txt", ["line 1", "field 'label'", "cannot read end point 'COMMAND_s'"]),
    ("text_bad_suffix.txt", ["line 1", "cannot read end point 'COMMAND_0_x'"]),
    ("text_end_without_start.txt", ["line 3", "end of PROMPT_0 has no start"]),
    ("text_start_without_end.txt", ["line 3", "start of PROMPT_0 has no end"]),
    ("text_end_before_start.txt", ["line 2", "ends at 2.0 before it starts at 4.0"]),
    ("text_duplicate_end.txt", ["line 3", "duplicate end point COMMAND_0_e (first on line 2)"]),
    ("text_nan.txt", ["line 1", "time is nan, must be a finite number"]),
    ("text_inf.txt", ["line 2", "time is inf, must be a finite number"]),
    ("text_empty.txt", ["empty demonstration file"]),
    ("text_only_transitions.txt", ["no non-transition (robot) action"]),
    ("text_three_fields.txt", ["line 1", "expected 'LABEL_k_s TIME'"]),
    ("yaml_wrong_format.yaml", ["line 1", "field 'format'", "unknown format 'tcg-bt-demos/7'"]),
    ("yaml_bad_time.yaml", ["line 4", "demonstrations[0].actions[0].start", "cannot read time 'zero'"]),
    ("yaml_end_before_start.yaml", ["line 4", "demonstrations[0].actions[0].end", "before it starts"]),
    ("yaml_missing_end.yaml", ["line 4", "demonstrations[0].actions[0]", "missing end"]),
    ("yaml_not_yaml.yaml", ["line 2", "not valid YAML"]),
    ("yaml_no_demonstrations.yaml", ["field 'demonstrations'", "missing 'demonstrations'"]),
    ("yaml_nan.yaml", ["line 4", "time is nan"]),
    ("yaml_duplicate_name.yaml", ["line 5", "field 'name'", "duplicate demonstration name 'a'"]),
    ("yaml_only_transitions.yaml", ["no non-transition (robot) action"]),
    ("yaml_action_not_a_list.yaml", ["line 4", "an action is [LABEL, START, END]"]),
]

MODEL_CASES = [
    ("model_wrong_version.yaml", ["field 'format'", "unsupported model format 'tcg-bt/99'"]),
    ("model_corrupt.yaml", ["line 3", "corrupt model file"]),
    ("model_not_a_mapping.yaml", ["not a tcg-bt model"]),
    ("model_bad_duration.yaml", ["field 'nodes.ABORT.duration'", "expected float, got str"]),
    ("model_unknown_edge_node.yaml", ["field 'edges[", "unknown node 'DANCE'"]),
    ("model_bad_fallback.yaml", ["field 'fallback'", "fallback 'SING' is not a node"]),
    ("model_bad_counts.yaml", ["counts must map actions to integers"]),
    ("model_unknown_feature.yaml", ["field 'groups[0].features'", "unknown context feature 'Q'"]),
]


TREE_CASES = [
    ("tree_not_xml.xml", ["not well-formed XML: mismatched tag: line 5"]),
    ("tree_unknown_node.xml", ["field 'TREE'", "Unsupported tag 'DanceMove'"]),
    ("tree_missing_action.xml", ["the model has action(s) ABORT with no subtree"]),
    ("tree_extra_action.xml", ["subtree(s) for SING which the model lacks"]),
    ("tree_bad_attribute.xml", ["on_failure must be one of ('fail', 'continue'), got 'shrug'"]),
    ("tree_no_build.py", ["a tree module must define build(model, clock"]),
]


@pytest.mark.parametrize("name,says", TREE_CASES, ids=[c[0] for c in TREE_CASES])
def test_malformed_trees(capsys, name, says):
    model = HERE.parent.parent / "models" / "object_naming.yaml"
    assert main(["run", str(HERE / name), "--model", str(model), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert name in err
    for s in says:
        assert s in err, err


@pytest.mark.parametrize("name,says", DEMO_CASES, ids=[c[0] for c in DEMO_CASES])
def test_malformed_demonstrations(tmp_path, capsys, name, says):
    out = tmp_path / "model.yaml"
    assert main(["learn", str(HERE / name), "--transitions", "CORRECT", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert name in err
    for s in says:
        assert s in err, err
    assert not out.exists() and not list(tmp_path.iterdir())


@pytest.mark.parametrize("name,says", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_malformed_models(capsys, name, says):
    assert main(["show", str(HERE / name)]) == 2
    err = capsys.readouterr().err
    assert name in err
    for s in says:
        assert s in err, err


ARG_CASES = [
    (["learn", str(HERE.parent.parent / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "{out}", "--tolerance", "-1"], "tolerance must be a finite number >= 0"),
    (["learn", "--tolerance", "soon"], "invalid float value: 'soon'"),
    (["learn"], "give demonstration files or folders, or --bag"),
    (["demos", "object_naming", "{out}", "--n", "0"], "--n must be at least 1"),
    (["demos", "cooking", "{out}"], "invalid choice: 'cooking'"),
    (["demos", "object_naming", "{out}", "--n", "5", "--split", "9"], "--split must be between 1 and 4"),
    (["replay", "/no/such/model.yaml", "x"], "cannot read model"),
]


@pytest.mark.parametrize("argv,says", ARG_CASES, ids=[" ".join(a[:2]) + "|" + s[:20] for a, s in ARG_CASES])
def test_bad_arguments(tmp_path, capsys, argv, says):
    out = tmp_path / "out"
    argv = [a.replace("{out}", str(out)) for a in argv]
    assert main(argv) == 2
    assert says in capsys.readouterr().err
    assert not out.exists()


def test_corpus_is_complete():
    files = {p.name for p in HERE.iterdir()}
    assert files == {c[0] for c in DEMO_CASES + MODEL_CASES + TREE_CASES}
    assert len(files) + len(ARG_CASES) >= 25
