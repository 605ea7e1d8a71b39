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
    # issue 13: hostile input
    ("yaml_name_not_scalar.yaml", ["line 2", "field 'name'", "expected a label or name, got a list"]),
    ("yaml_key_not_scalar.yaml", ["line 2", "demonstrations[0].<key>", "expected a label or name, got a list"]),
    ("yaml_label_not_scalar.yaml", ["line 4", "demonstrations[0].actions[0].label",
                                    "expected a label or name, got a mapping"]),
    ("yaml_huge_int.yaml", ["line 4", "demonstrations[0].actions[0].end", "integer of 5000 digits (at most 15)"]),
    ("yaml_duplicate_key.yaml", ["line 5", "field 'demonstrations[0]'", "duplicate key 'actions'"]),
    ("yaml_alias_bomb.yaml", ["line 9", "not valid YAML: more than 64 alias references"]),
    ("yaml_nested_too_deep.yaml", ["line 1", "not valid YAML: exceeded maximum nesting depth"]),
    ("yaml_time_out_of_range.yaml", ["line 4", "demonstrations[0].actions[0].start",
                                     "time -1e+308 is out of range [-1e+12, 1e+12] s"]),
    ("yaml_reserved_timeout.yaml", ["field 'label'", "transition 'TIMEOUT' has a reserved name"]),
    ("text_time_out_of_range.txt", ["line 1", "field 'time'", "time -1e+308 is out of range"]),
    ("text_huge_time.txt", ["line 2", "field 'time'", "time is inf, must be a finite number"]),
    ("text_huge_index.txt", ["line 1", "field 'label'", "cannot read end point 'COMMAND_999",
                             "... (5010 characters)"]),
    ("text_not_utf8.txt", ["line 3", "not UTF-8 text: byte 0xff at offset 43"]),
    ("text_reserved_end.txt", ["field 'label'", "robot action 'END' has a reserved name"]),
    ("text_reserved_start.txt", ["field 'label'", "robot action 'START' has a reserved name"]),
    ("text_not_demonstrations.txt", ["line 1", "expected 'LABEL_k_s TIME' or 'LABEL_k_e TIME', got 1 field"]),
]

# what a message must never show: the content of someone else's file beyond the offending token
NEVER_ECHOED = {"text_not_demonstrations.txt": ["root:x", "/bin/bash", "daemon"]}

MODEL_CASES = [
    ("model_wrong_version.yaml", ["field 'format'", "unsupported model format 'tcg-bt/99'"]),
    ("model_corrupt.yaml", ["line 3", "corrupt model file"]),
    ("model_not_a_mapping.yaml", ["not a tcg-bt model"]),
    ("model_bad_duration.yaml", ["field 'nodes.ABORT.duration'", "expected float, got str"]),
    ("model_unknown_edge_node.yaml", ["field 'edges[", "unknown node 'DANCE'"]),
    ("model_bad_fallback.yaml", ["field 'fallback'", "fallback 'SING' is not a node"]),
    ("model_bad_counts.yaml", ["counts must map actions to integers"]),
    ("model_unknown_feature.yaml", ["field 'groups[0].features'", "unknown context feature 'Q'"]),
    # issue 13: hostile input
    ("model_alias_bomb.yaml", ["line 14", "corrupt model file: more than 64 alias references"]),
    ("model_recursive_alias.yaml", ["line 68", "corrupt model file: recursive alias"]),
    ("model_nested_too_deep.yaml", ["line 2", "exceeded maximum nesting depth"]),
    ("model_duplicate_key.yaml", ["line 3", "duplicate key 'tolerance' (first on line 2)"]),
    ("model_key_not_scalar.yaml", ["line 8", "a mapping key must be a scalar"]),
    ("model_huge_int.yaml", ["line 8", "integer of 5000 digits (at most 15)"]),
    ("model_not_utf8.yaml", ["line 4", "not UTF-8 text: byte 0xff at offset 62"]),
    ("model_factors_not_a_map.yaml", ["field 'groups[0].factors'", "expected a mapping, got list"]),
    ("model_summary_a_list.yaml", ["field 'summary'", "expected a mapping, got list"]),
    ("model_zero_count.yaml", ["field 'nodes.REWARD.count'", "must be at least 1, got 0"]),
    ("model_bool_count.yaml", ["field 'nodes.COMMAND.count'", "expected int, got bool"]),
    ("model_terminal_above_count.yaml", ["field 'nodes.REWARD.terminal'", "must be at most 90, got 91"]),
    ("model_negative_edge_count.yaml", ["field 'edges[2].count'", "must be at least 1, got -21"]),
    ("model_zero_table_count.yaml", ["field 'groups[0].tables[0].counts.0|0|0.REWARD'", "must be at least 1, got 0"]),
    ("model_negative_duration.yaml", ["field 'nodes.REWARD.duration'", "must be at least 0, got -1.49"]),
    ("model_huge_duration.yaml", ["field 'nodes.REWARD.duration'", "must be at most 2e+12, got 1e+308"]),
    ("model_negative_tolerance.yaml", ["field 'tolerance'", "must be at least 0, got -0.05"]),
    ("model_unknown_relations.yaml", ["field 'relations'", "unknown relations 'rcc8', expected one of allen, point"]),
    ("model_unknown_trigger.yaml", ["field 'edges[2].trigger'", "trigger 'SNEEZE' is neither a transition nor TIMEOUT"]),
    ("model_reserved_node.yaml", ["field 'nodes.END'", "'END' is reserved (the model's own marker)"]),
    ("model_reserved_transition.yaml", ["field 'transitions'", "'TIMEOUT' is reserved (the trigger of a timeout)"]),
]


TREE_CASES = [
    ("tree_not_xml.xml", ["not well-formed XML: mismatched tag: line 5"]),
    ("tree_unknown_node.xml", ["field 'TREE'", "Unsupported tag 'DanceMove'"]),
    ("tree_missing_action.xml", ["the model has action(s) ABORT with no subtree"]),
    ("tree_extra_action.xml", ["subtree(s) for SING which the model lacks"]),
    ("tree_bad_attribute.xml", ["on_failure must be one of ('fail', 'continue'), got 'shrug'"]),
    ("tree_no_build.py", ["a tree module must define build(model, clock"]),
    # issue 13: trees that are too big, refer to missing files, or whose code fails
    ("tree_subtree_bomb.xml", ["field 'TREE'", "the tree has more than 10000 nodes once its SubTrees are expanded"]),
    ("tree_too_deep.xml", ["field 'TREE'", "the tree is nested more than 100 levels deep"]),
    ("tree_subtree_loop.xml", ["field 'TREE'", "SubTree 't0' includes itself"]),
    ("tree_entity_bomb.xml", ["field 'TREE'", "not well-formed XML: limit on input amplification factor"]),
    ("tree_include_missing.xml", ["field 'TREE'", "<Include> of a missing file 'no_such_tree.xml'"]),
    ("tree_raises.py", ["field 'TREE'", "the tree code raised RuntimeError: the gripper is not calibrated"]),
    ("tree_import_fails.py", ["the tree code raised ModuleNotFoundError: No module named 'no_such_module_for_tcg_bt'"]),
    ("tree_recurses.py", ["the tree code recursed without end (RecursionError)"]),
    ("tree_sys_exit.py", ["the tree code called sys.exit(0)"]),
    ("tree_not_a_behaviour.py", ["build() returned str, not a py_trees behaviour"]),
]


@pytest.mark.parametrize("name,says", TREE_CASES, ids=[c[0] for c in TREE_CASES])
def test_malformed_trees(capsys, name, says):
    model = HERE.parent.parent / "tcg_bt" / "models" / "object_naming.yaml"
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
    for secret in NEVER_ECHOED.get(name, []):
        assert secret not in err, err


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
    # issue 13
    (["learn", "--tolerance", "1e300", "x"], "tolerance must be a finite number >= 0 and <= 1e+12"),
    (["learn", "--tolerance", "nan", "x"], "tolerance must be a finite number >= 0"),
    (["learn", str(HERE.parent.parent / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "/no/such/folder/m.yaml"], "the folder does not exist"),
    (["learn", str(HERE.parent.parent / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", str(HERE)], "is a folder, expected a file name"),
    (["learn", str(HERE.parent.parent / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "/dev/null"], "cannot write model: it is a device; refusing to replace it"),
    (["demos", "packaging", "{out}", "--items", "-2"], "--items must be between 1 and 1000, got -2"),
    (["demos", "object_naming", "{out}", "--max-prompts", "-1"], "--max-prompts must be between 0 and 100"),
    (["demos", "object_naming", "{out}", "--n", "100000000"], "--n must be between 1 and 1000000"),
    (["experiments", "--quick", "--plot", "/no/such/folder/noise.png"], "the folder does not exist"),
    (["run", "object_naming", "--hz", "1e7"], "--hz must be a positive number up to 1000"),
    (["run", "object_naming", "--hz", "nan"], "--hz must be a positive number"),
    (["run", "object_naming", "--max-time", "1e9"], "--max-time must be a positive number up to 86400"),
    (["run", "object_naming", "--hz", "1000", "--max-time", "80000"], "--hz x --max-time is more than 2,000,000 ticks"),
    (["show", "/dev/null"], "cannot read model: a device, expected a regular file"),
    (["show", str(HERE)], "cannot read model: a folder, expected a regular file"),
    # issue 12: calibration files
    (["learn", str(HERE.parent.parent / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "{out}", "--perception-from", "/no/such/clean"], "/no/such/clean: no such file or folder"),
    (["learn", str(HERE.parent.parent / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "{out}", "--perception-from", str(HERE / "text_bad_suffix.txt")],
     "cannot read end point 'COMMAND_0_x'"),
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
