"""The corpus of malformed inputs (tests/acceptance/malformed/): each gives its exact error, exit 2, no output."""
import os
from pathlib import Path

import pytest

from tcg_bt.programs.cli import main
from tests.tree_edits import set_at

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
    # an adversarial pass: scalars the safe constructor cannot build (a ValueError with a traceback)
    ("yaml_date_out_of_range.yaml", ["line 4", "demonstrations[0].actions[0].start",
                                     "cannot read '2001-02-30' as timestamp"]),
    ("yaml_tag_not_an_int.yaml", ["line 4", "demonstrations[0].actions[0].start", "cannot read 'zero' as int"]),
    ("yaml_hex_huge.yaml", ["line 4", "demonstrations[0].actions[0].start", "integer of 5000 digits (at most 15)"]),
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
    # issue 23: a 3 KB valid-looking model that asked for 2,000,002 decisions of replay
    ("model_zero_lengths_longest_huge.yaml", ["field 'summary.longest'", "must be at most 10000, got 1000000"]),
    # an adversarial pass: scalars the safe constructor cannot build (a ValueError with a traceback)
    ("model_tag_not_a_float.yaml", ["line 8", "corrupt model file: cannot read 'fast' as float"]),
    ("model_date_out_of_range.yaml", ["line 5", "corrupt model file: cannot read '2001-02-30' as timestamp"]),
    # ... and a perception model naming what the model lacks (loaded without a word before)
    ("model_onset_unknown_node.yaml", ["field 'perception.labels.CORRECT.onsets[0]'", "unknown node 'DANCE'"]),
    ("model_perception_not_a_transition.yaml", ["field 'perception.labels.SNEEZE'",
                                                "'SNEEZE' is not a transition of the model"]),
    ("model_turns_twice.yaml", ["field 'perception.turns[1]'", "the turns of 'COMMAND' are listed twice"]),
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
    # an adversarial pass: attributes py_trees leaves as strings, a tree py_trees asserts on, an
    # encoding expat does not know (each a traceback, exit 1; the first two inside a tick)
    ("tree_attribute_not_converted.xml", ["field 'TREE'", "attribute policy='whenever' is not an OneShotPolicy"]),
    ("tree_injected_attribute.xml", ["field 'TREE'", "attribute 'clock' of <TCGSelector> (name 'tcg'): "
                                                     "the loader gives the model, clock, human, executor"]),
    ("tree_min_confidence_nan.xml", ["field 'TREE'", "min_confidence must be a number from 0 to 1, got nan"]),
    ("tree_duration_nan.xml", ["field 'TREE'", "NaoAction 'PROMPT': duration must be a finite number of "
                                               "seconds >= 0, got nan"]),
    ("tree_two_roots.xml", ["field 'TREE'", "must have exactly one child (the root node), but found 2"]),
    ("tree_unknown_encoding.xml", ["field 'TREE'", "not well-formed XML: unknown encoding: klingon"]),
    ("tree_inspection_nan.xml", ["field 'TREE'", "inspection delay and duration must be finite and >= 0, "
                                                 "got (nan, nan)"]),
]


@pytest.mark.parametrize("name,says", TREE_CASES, ids=[c[0] for c in TREE_CASES])
def test_malformed_trees(capsys, name, says):
    task = "packaging" if "inspection" in name else "object_naming"
    model = HERE.parents[2] / "tcg_bt" / "models" / f"{task}.yaml"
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
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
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
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "/no/such/folder/m.yaml"], "the folder does not exist"),
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", str(HERE)], "is a folder, expected a file name"),
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "/dev/null"], "cannot write model: it is a device; refusing to replace it"),
    (["demos", "packaging", "{out}", "--items", "-2"], "--items must be between 1 and 100, got -2"),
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
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "{out}", "--perception-from", "/no/such/clean"], "/no/such/clean: no such file or folder"),
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", "{out}", "--perception-from", str(HERE / "text_bad_suffix.txt")],
     "cannot read end point 'COMMAND_0_x'"),
    # issue 23: empty names, numbers that are not seconds, a tick rate that never ticks
    (["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS",
      "-o", ""], "field '-o': an empty file name"),
    (["learn", "--update", "", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train")],
     "field '--update': an empty file name"),
    (["demos", "object_naming", ""], "field 'OUT': cannot write demonstrations: an empty folder name"),
    (["run", "object_naming", "--hz", "1e-300"], "field '--hz': --hz must be at least 0.01 (a tick every 100 s), got 1e-300"),
    (["run", "packaging", "--human", "nan:1"], "field '--human': 'nan' is not a number of seconds (finite, at most 86400)"),
    (["run", "packaging", "--human", "inf"], "field '--human': 'inf' is not a number of seconds"),
    (["run", "packaging", "--human", "5, 2.5, 0.4:1e300"], "field '--human': '1e300' is not a number of seconds"),
    # an adversarial pass: runs that never end (10^12 sessions), 231 s to refuse 1000 items (each
    # placement looks at every inspection so far), an empty --model read as no --model
    (["soak", "--n", str(10**12)], "field '--n': --n must be between 1 and 1000000, got 1000000000000"),
    (["demos", "packaging", "{out}", "--items", "1000"], "--items must be between 1 and 100, got 1000"),
    (["run", "packaging", "--model", ""], "field '--model': an empty file name"),
    (["run", "object_naming", "--human", ""], "field '--human': empty: give random, none, a script or a file"),
    # ... and a script's bad token quoted whole (500 characters), as no other message does
    (["run", "object_naming", "--human", "correct@" + "x" * 500],
     "unknown timing 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx'... (500 characters)"),
]


def test_a_script_longer_than_a_file_name_is_a_script(capsys):
    """`--human` with 10,000 turns is a script, not a file whose name is too long (exit 2,
    `File name too long` quoting the whole script: Path.exists raises ENAMETOOLONG)."""
    assert main(["run", "object_naming", "--human", ", ".join(["incorrect"] * 10_000), "--quiet"]) == 0
    assert "INCORRECT" in capsys.readouterr().out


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


# --- issue 23: hostile kept statistics (what `learn --update` merges and fits) -----------------
# Each case edits the statistics block of a real model (learned from three simulated sessions
# with --keep-statistics: nodes ABORT, COMMAND, PROMPT, REWARD; transitions CORRECT, INCORRECT).
def _node_renamed(old, new):
    def edit(s):
        s["nodes"][new] = s["nodes"].pop(old)
    return edit


def _node_copied(old, new):
    def edit(s):
        s["nodes"][new] = dict(s["nodes"][old])
    return edit


def _deleted(key):
    return lambda s: s.pop(key)


def _edge_twice(s):
    s["edges"].append(list(s["edges"][0]))


def _perception_label_copied(s):
    labels = s["perception"]["labels"]
    labels["SNEEZE"] = labels["CORRECT"]


def _transition_added(name):
    return lambda s: s["transitions"].append(name)


NAN = float("nan")
STATISTICS_CASES = [
    ("tolerance_nan", set_at(["tolerance"], NAN), ["field 'statistics.tolerance'", "must be finite, got nan"]),
    ("tolerance_negative", set_at(["tolerance"], -0.05),
     ["field 'statistics.tolerance'", "must be at least 0, got -0.05"]),
    ("tolerance_text", set_at(["tolerance"], "soon"), ["field 'statistics.tolerance'", "expected float, got str"]),
    ("missing_tolerance", _deleted("tolerance"), ["field 'statistics.tolerance'", "missing field"]),
    ("longest_huge", set_at(["longest"], 10**14),
     ["field 'statistics.longest'", "must be at most 10000, got 100000000000000"]),
    ("longest_disagrees", set_at(["longest"], 7),
     ["field 'statistics.longest'", "counts disagree: the longest sequence has 6 decisions, expected 7"]),
    ("demonstrations_zero", set_at(["demonstrations"], 0),
     ["field 'statistics.demonstrations'", "must be at least 1, got 0"]),
    ("transition_reserved", _transition_added("TIMEOUT"),
     ["field 'statistics.transitions'", "'TIMEOUT' is reserved (the trigger of a timeout)"]),
    ("node_END", _node_renamed("REWARD", "END"),
     ["field 'statistics.nodes.END'", "'END' is reserved (the model's own marker)"]),
    ("node_is_a_transition", _node_copied("REWARD", "CORRECT"),
     ["field 'statistics.nodes.CORRECT'", "'CORRECT' is both an action and a transition"]),
    ("nodes_a_list", set_at(["nodes"], []),
     ["field 'statistics.nodes'", "expected a mapping of the nodes' counts"]),
    ("node_a_list", set_at(["nodes", "COMMAND"], [1]),
     ["field 'statistics.nodes.COMMAND'", "expected a mapping, got list"]),
    ("duration_negative", set_at(["nodes", "COMMAND", "duration"], ["-5/1", 3]),
     ["field 'statistics.nodes.COMMAND.duration'", "a sum out of range for 3 values of at least 0"]),
    ("duration_not_a_sum", set_at(["nodes", "COMMAND", "duration"], ["abc", 3]),
     ["field 'statistics.nodes.COMMAND.duration'", "expected a sum \"NUM/DEN\", got 'abc'"]),
    ("duration_zero_denominator", set_at(["nodes", "COMMAND", "duration"], ["1/0", 3]),
     ["field 'statistics.nodes.COMMAND.duration'", "a sum with denominator 0"]),
    ("duration_huge", set_at(["nodes", "COMMAND", "duration"], ["9" * 400 + "/1", 3]),
     ["field 'statistics.nodes.COMMAND.duration'", "a sum out of range"]),
    ("start_negative", set_at(["nodes", "COMMAND", "start"], -1),
     ["field 'statistics.nodes.COMMAND.start'", "must be at least 0, got -1"]),
    ("starts_disagree", set_at(["nodes", "PROMPT", "start"], 1),
     ["field 'statistics.nodes'", "counts disagree: the nodes' starts add up to 4, expected 3"]),
    ("gaps_disagree", set_at(["nodes", "PROMPT", "gap", 1], 9),
     ["field 'statistics.nodes.PROMPT.gap'", "counts disagree: 9 gaps + 0 endings, expected 10"]),
    ("onset_nan", set_at(["nodes", "PROMPT", "onset"], NAN),
     ["field 'statistics.nodes.PROMPT.onset'", "must be finite, got nan"]),
    ("edge_unknown_node", set_at(["edges", 0, 1], "DANCE"),
     ["field 'statistics.edges[0]'", "unknown node 'DANCE' as destination"]),
    ("edge_unknown_trigger", set_at(["edges", 0, 2], "SNEEZE"),
     ["field 'statistics.edges[0]'", "trigger 'SNEEZE' is neither a transition nor TIMEOUT"]),
    ("edge_twice", _edge_twice,
     ["field 'statistics.edges[7]'", "edge COMMAND -> PROMPT on INCORRECT is listed twice"]),
    ("edge_count_disagrees", set_at(["edges", 0, 4], 2),
     ["field 'statistics.nodes.COMMAND.gap'", "counts disagree: the edges from COMMAND count 4, the node's gaps 3"]),
    ("sequence_unknown_node", set_at(["sequences", 0, 1, 0, 0], "DANCE"),
     ["field 'statistics.sequences[0][1][0]'", "unknown node 'DANCE'"]),
    ("sequence_unknown_relation", set_at(["sequences", 0, 1, 0, 2], "xx"),
     ["field 'statistics.sequences[0][1][0]'", "unknown relation 'xx' for relations 'allen'"]),
    ("sequence_wrong_next", set_at(["sequences", 0, 1, 0, 3], "ABORT"),
     ["field 'statistics.sequences[0][1][0]'", "next action 'ABORT', expected 'PROMPT' (the following step)"]),
    ("sequence_not_ended", set_at(["sequences", 0, 1, 3, 3], "PROMPT"),
     ["field 'statistics.sequences[0][1][3]'", "next action 'PROMPT', expected 'END' (the end)"]),
    ("sequence_zero_times", set_at(["sequences", 0, 0], 0),
     ["field 'statistics.sequences[0][0]'", "must be at least 1, got 0"]),
    ("hist_bin_huge", set_at(["perception", "labels", "INCORRECT", "hist", 0, 0], 10**14),
     ["field 'statistics.perception.labels.INCORRECT.hist[0]'", "must be at most 71, got 100000000000000"]),
    ("hist_bin_a_list", set_at(["perception", "labels", "INCORRECT", "hist", 0], [[1], 1]),
     ["field 'statistics.perception.labels.INCORRECT.hist[0]'", "expected an integer bin, got list"]),
    ("hist_disagrees", set_at(["perception", "labels", "INCORRECT", "hist", 0, 1], 2),
     ["field 'statistics.perception.labels.INCORRECT.hist'", "counts disagree: the histogram counts 4, expected 3"]),
    ("perception_no_lowest", set_at(["perception", "labels", "INCORRECT", "lowest"], []),
     ["field 'statistics.perception.labels.INCORRECT.lowest'", "expected a list of the 3 shortest durations"]),
    ("perception_unknown_label", _perception_label_copied,
     ["field 'statistics.perception.labels.SNEEZE'", "'SNEEZE' is not a transition"]),
    ("options_unknown_fallback", set_at(["options", "fallback"], "SING"),
     ["field 'statistics.options.fallback'", "fallback 'SING' is not a node, auto or null"]),
]


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    """A model learned with --keep-statistics (as plain data) and a folder of new sessions."""
    from sim_humans.operator import TRANSITIONS, generate, write_set
    from tcg_bt import learn
    from tcg_bt.model import to_dict
    base = to_dict(learn(generate("object_naming", 3, seed=2), TRANSITIONS["object_naming"],
                         keep_statistics=True))
    more = tmp_path_factory.mktemp("more")
    write_set(generate("object_naming", 2, seed=5), more, transitions=TRANSITIONS["object_naming"])
    return base, more


@pytest.mark.parametrize("name,edit,says", STATISTICS_CASES, ids=[c[0] for c in STATISTICS_CASES])
def test_hostile_statistics_are_refused_by_load_and_update(tmp_path, capsys, kept, name, edit, says):
    import copy
    import yaml
    base, more = kept
    d = copy.deepcopy(base)
    edit(d["statistics"])
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    out = tmp_path / "out.yaml"
    for argv in (["show", str(path)],
                 ["learn", "--update", str(path), str(more), "-o", str(out)],
                 ["learn", "--update", str(path), str(more), "-o", str(path)]):
        before = path.read_bytes()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert f"{path}, " in err, err
        for s in says:
            assert s in err, err
        assert "Traceback" not in err
        assert not out.exists() and path.read_bytes() == before
        assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_statistics_cases_cover_the_issue():
    """The 21 kinds of hostile block of issue 23, and more: every field of the block."""
    assert len(STATISTICS_CASES) >= 21


# --- issue 23: models whose fields are each valid but disagree with each other -----------------
# Each case edits the shipped object naming model (groups[0]: ABORT, PROMPT, REWARD with
# context L+T+K; groups[1]: COMMAND with context T; 123 demonstrations).
def _edges_of_prompt_only_loop(m):
    m["edges"] = [e for e in m["edges"] if not (e["origin"] == "PROMPT" and e["destination"] != "PROMPT")]
    m["nodes"]["PROMPT"]["count"] = 193


def _edge_repeated(m):
    m["edges"].append(dict(m["edges"][0]))


def _k_factor(value):
    def edit(m):
        m["groups"][0]["factors"]["K"][value] = "0"
    return edit


def _context_not_an_id(m):
    m["groups"][1]["tables"][0]["counts"] = {"0": {"REWARD": 21}, "1": {"PROMPT": 25},
                                             "2": {"PROMPT": 25}, "7": {"PROMPT": 52}}


CONSISTENCY_CASES = [
    ("node_outside_its_group", set_at(["groups", 0, "members"], ["ABORT", "REWARD"]),
     ["field 'nodes.PROMPT.group'", "the node is a member of no group (its group says 0)"]),
    ("member_of_two_groups", set_at(["groups", 1, "members"], ["COMMAND", "PROMPT"]),
     ["field 'groups[1].members'", "node 'PROMPT' is a member of groups[0] and of groups[1]"]),
    ("wrong_group_index", set_at(["nodes", "PROMPT", "group"], 1),
     ["field 'nodes.PROMPT.group'", "group 1, but the node is a member of groups[0]"]),
    ("no_start_node", set_at(["nodes", "COMMAND", "start"], 0),
     ["field 'nodes'", "no start node (every node has start 0): a session could not begin"]),
    ("no_terminal_node", lambda m: (set_at(["nodes", "ABORT", "terminal"], 0)(m),
                                    set_at(["nodes", "REWARD", "terminal"], 0)(m)),
     ["field 'nodes'", "no terminal node (every node has terminal 0): a session could never end"]),
    ("starts_and_endings_disagree", set_at(["nodes", "COMMAND", "start"], 100),
     ["field 'nodes'", "counts disagree: the nodes' starts add up to 100, their endings to 123"]),
    ("summary_demonstrations_disagree", set_at(["summary", "demonstrations"], 100),
     ["field 'summary.demonstrations'", "counts disagree: 100 demonstrations, the nodes' starts add up to 123"]),
    ("node_count_disagrees", set_at(["nodes", "PROMPT", "count"], 300),
     ["field 'nodes.PROMPT.count'", "the edges from PROMPT count 295 and it ended 0 demonstrations, "
                                    "so count should be 295, got 300"]),
    ("edge_twice", _edge_repeated,
     ["field 'edges[8]'", "edge COMMAND -> PROMPT on INCORRECT is also edges[0]"]),
    ("cycle_without_end", _edges_of_prompt_only_loop,
     ["field 'nodes.PROMPT'", "no path from this node to a terminal node: a session that gets here could never end"]),
    ("unused_factor_id", set_at(["groups", 1, "factors", "T", "TIMEOUT"], "3"),
     ["field 'groups[1].factors.T'", "factor id(s) '3' of T that no context of groups[1].tables[0] uses"]),
    ("context_not_a_factor_id", _context_not_an_id,
     ["field 'groups[1].tables[0].counts'", "context value '7' of T is no factor id of groups[1].factors.T"]),
    ("factors_of_an_unused_feature", set_at(["groups", 1, "factors", "L"], {"COMMAND": "0"}),
     ["field 'groups[1].factors.L'", "factors of 'L', a feature the group does not use"]),
    ("k_factor_x", _k_factor("x"),
     ["field 'groups[0].factors.K'", "K values are occurrence numbers 1 to 10000, got 'x'"]),
    ("k_factor_1e400", _k_factor("1e400"),
     ["field 'groups[0].factors.K'", "K values are occurrence numbers 1 to 10000, got '1e400'"]),
    ("k_factor_huge", _k_factor("10001"),
     ["field 'groups[0].factors.K'", "K values are occurrence numbers 1 to 10000, got '10001'"]),
    ("table_counts_disagree", set_at(["groups", 1, "tables", 1, "counts", "()"], {"PROMPT": 102, "REWARD": 20}),
     ["field 'groups[1].tables[1].counts'", "counts disagree: the table counts 122 decisions, "
                                            "the group's members occurred 123 times"]),
    ("first_table_not_the_groups", set_at(["groups", 1, "tables", 0], {"features": [], "counts": {
        "()": {"PROMPT": 102, "REWARD": 21}}}),
     ["field 'groups[1].tables[0].features'", "the first table's features are (none), the group's T"]),
    ("summary_longest_huge", set_at(["summary", "longest"], 10**6),
     ["field 'summary.longest'", "must be at most 10000, got 1000000"]),
]


@pytest.mark.parametrize("name,edit,says", CONSISTENCY_CASES, ids=[c[0] for c in CONSISTENCY_CASES])
def test_inconsistent_models_are_refused(tmp_path, capsys, name, edit, says):
    import yaml
    d = yaml.safe_load((HERE.parents[2] / "models" / "object_naming.yaml").read_text())
    edit(d)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    for argv in (["show", str(path)], ["replay", str(path), str(HERE.parents[2] / "tcg_bt" / "data"
                                                                / "object_naming" / "validation")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"{path}, " in err, err
        for s in says:
            assert s in err, err


# --- issue 23: the command lines of the second pass, each with its exit status and message -------
# (what is not a file of the corpus above: folders, names, outputs; the statistics blocks and
# inconsistent models are above, the ROS node's requests in tests/test_ros_requests.py, Ctrl-C
# and closed pipes in tests/test_reliability.py)
TRAIN = HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"


def _folder_with_strays(tmp):
    f = tmp / "f"
    f.mkdir()
    (f / "p000.txt").write_bytes((TRAIN / "packaging_000.txt").read_bytes())
    (f / "p000.txt.bak").write_bytes((TRAIN / "packaging_000.txt").read_bytes())
    (f / "README.md").write_text("notes\n")
    return ["learn", str(f), "--transitions", "INS", "-o", str(tmp / "m.yaml"), "-v"]


def _file_and_its_folder(tmp):
    argv = _folder_with_strays(tmp)
    return argv[:2] + [str(tmp / "f" / "p000.txt")] + argv[2:-1]


def _folder_of_strays_only(tmp):
    g = tmp / "g"
    g.mkdir()
    (g / "README.md").write_text("notes\n")
    return ["learn", str(g), "--transitions", "INS", "-o", str(tmp / "m.yaml")]


def _name_not_utf8(tmp):
    name = os.fsdecode(os.fsencode(str(tmp)) + b"/x\xff.txt")
    Path(name).write_bytes((TRAIN / "packaging_000.txt").read_bytes())
    return ["learn", name, "--transitions", "INS", "-o", str(tmp / "m.yaml")]


def _demos_into_a_file(tmp):
    (tmp / "file").write_text("x\n")
    return ["demos", "packaging", str(tmp / "file"), "--n", "2"]


def _demos_under_a_file(tmp):
    (tmp / "file").write_text("x\n")
    return ["demos", "packaging", str(tmp / "file" / "sub"), "--n", "2"]


def _update_of_a_model_without_statistics(tmp):
    return ["learn", "--update", str(HERE.parents[2] / "tcg_bt" / "models" / "packaging.yaml"),
            str(TRAIN), "-o", str(tmp / "m.yaml")]


ISSUE_23_CASES = [
    # name, argv, exit status, what stderr says, the files the command leaves in tmp
    ("folder_strays_skipped", _folder_with_strays, 0,
     ["f/README.md: not a demonstration file (names end in .txt, .yaml, .yml)",
      "f/p000.txt.bak: not a demonstration file", "from 1 demonstrations"], {"f", "m.yaml"}),
    ("file_and_its_folder_read_once", _file_and_its_folder, 0,
     ["f/p000.txt: given twice: read once", "from 1 demonstrations"], {"f", "m.yaml"}),
    ("folder_of_strays_only", _folder_of_strays_only, 2,
     ["g: folder holds no demonstration files (names ending in .txt, .yaml, .yml); "
      "1 other file(s) skipped, such as 'README.md'"], {"g"}),
    ("file_name_not_utf8", _name_not_utf8, 0, ["from 1 demonstrations"], None),
    ("demos_into_a_file", _demos_into_a_file, 2,
     ["file: cannot write demonstrations: it is a file, expected a folder"], {"file"}),
    ("demos_under_a_file", _demos_under_a_file, 2,
     ["file/sub: cannot write demonstrations:", "file is a file, not a folder"], {"file"}),
    ("update_without_statistics", _update_of_a_model_without_statistics, 2,
     ["packaging.yaml, field 'statistics': the model keeps no statistics to update (learn it "
      "with --keep-statistics)"],
     set()),
]


@pytest.mark.parametrize("name,make,status,says,left", ISSUE_23_CASES, ids=[c[0] for c in ISSUE_23_CASES])
def test_issue_23_command_lines(tmp_path, capsys, name, make, status, says, left):
    argv = make(tmp_path)
    assert main(argv) == status
    out, err = capsys.readouterr()
    for s in says:
        assert s in err + out, err
    assert "Traceback" not in err
    if left is not None:
        assert {p.name for p in tmp_path.iterdir()} == left
    if name == "file_name_not_utf8":
        assert "x\\xff.txt" in (tmp_path / "m.yaml").read_text()
