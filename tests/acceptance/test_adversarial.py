"""An adversarial pass over the Python API: what code hands the library is checked as files are.

Each case was broken before: a NaN, infinite or reversed action made in code was learned as a
node of that duration (and the model could not be saved), a string instead of demonstrations
or a model ended in an AttributeError, selector options that are NaN or not numbers made every
response quietly discarded.
"""
import math

import pytest

from tcg_bt import Demonstration, InputError, PolicySelector, learn, load_model, save_model
from tcg_bt.demonstrations import Action

from .test_malformed import HERE

MODEL = HERE.parents[2] / "tcg_bt" / "models" / "packaging.yaml"


def _one(*actions):
    return [Demonstration("code", [Action(*a) for a in actions])]


LEARN_CASES = [
    ("nan_start", _one(("PICK", math.nan, 1.0)),
     "code, field 'actions[0].start': PICK: time nan is not a number of seconds within ±1e+12"),
    ("inf_end", _one(("PICK", 0.0, math.inf)),
     "code, field 'actions[0].end': PICK: time inf is not a number of seconds within ±1e+12"),
    ("reversed", _one(("PICK", 5.0, 1.0)), "code, field 'actions[0].end': PICK ends at 1.0 before it starts at 5.0"),
    ("time_text", _one(("PICK", "0", 1.0)), "field 'actions[0].start': PICK: time '0' is not a number"),
    ("label_int", _one((5, 0.0, 1.0)), "field 'actions[0].label': a label must be text, got int"),
    ("a_path", "tcg_bt/data/packaging/train", "field 'demos': expected a Demonstration, got str"),
]


@pytest.mark.parametrize("name,demos,says", LEARN_CASES, ids=[c[0] for c in LEARN_CASES])
def test_learn_checks_demonstrations_made_in_code(name, demos, says):
    with pytest.raises(InputError) as info:
        learn(demos, ["INS"])
    assert says in str(info.value)


def test_numbers_of_any_real_type_are_times():
    import numpy as np
    m = learn(_one(("PICK", np.float32(0), np.float32(1.5)), ("PLACE", 2, 3)), [])
    assert m.nodes["PICK"].duration == 1.5


@pytest.mark.parametrize("options,says", [
    ({"min_confidence": math.nan}, "min_confidence must be a number from 0 to 1, got nan"),
    ({"min_confidence": "high"}, "min_confidence must be a number from 0 to 1, got 'high'"),
    ({"min_confidence": 2.0}, "min_confidence must be a number from 0 to 1, got 2.0"),
    ({"tolerance": -0.1}, "tolerance must be a number from 0 to 1e+12, got -0.1"),
    ({"max_wait": math.inf}, "max_wait must be a number from 0 to 1e+12, got inf"),
    ({"perception": "no"}, "perception must be true or false, got 'no'"),
])
def test_selector_options_are_checked(options, says):
    with pytest.raises(ValueError, match=None) as info:
        PolicySelector(load_model(MODEL), **options)
    assert says in str(info.value)


def test_a_model_is_a_model():
    with pytest.raises(TypeError, match="load it first"):
        PolicySelector(str(MODEL))
    with pytest.raises(TypeError, match="expected a TCGModel, got NoneType"):
        save_model(None, "never-written.yaml")


# --- the command line: stdout that cannot be written ---------------------------------------------
@pytest.mark.parametrize("unbuffered", ["1", ""], ids=["PYTHONUNBUFFERED", "buffered"])
@pytest.mark.parametrize("argv", [
    ["learn", str(HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "train"), "--transitions", "INS"],
    ["show", str(MODEL)],
])
def test_stdout_on_a_full_file_system_is_exit_2_never_a_cut_output(tmp_path, argv, unbuffered):
    """`tcg-bt learn ... > M` where only 2 KB fit (`ulimit -f 2`): exit 2 naming stdout. Before,
    unbuffered (PYTHONUNBUFFERED=1) the model was cut at 2 KB with exit 0; buffered, the error
    was said, then the interpreter's flush at exit failed again (`Exception ignored`, status 120)."""
    import os
    import resource
    import subprocess
    import sys
    env = {**os.environ, "PYTHONUNBUFFERED": unbuffered}
    out = tmp_path / "out"
    with open(out, "wb") as f:
        proc = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", *argv], stdout=f,
                              stderr=subprocess.PIPE, env=env, timeout=120,
                              preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (2048, 2048)))
    err = proc.stderr.decode()
    assert proc.returncode == 2, err
    assert err.strip().splitlines() == [f"tcg-bt {argv[0]}: error: <stdout>: File too large"], err


# --- YAML demonstrations with merge keys ------------------------------------------------------------
MERGED = """format: tcg-bt-demos/1
demonstrations:
  - &first
    name: a
    actions:
      - [COMMAND, 0.0, 2.0]
      - [CORRECT, 2.5, 3.0]
      - [REWARD, 3.5, 5.0]
  - <<: *first
    name: b
  - <<: [{name: c}, *first]
"""


def test_yaml_demonstrations_with_merge_keys_read_as_the_safe_loader_reads_them():
    """Before: "missing list 'actions'" (a merge key was read as a key named <<)."""
    import yaml
    from tcg_bt.demonstrations.yaml_format import parse_yaml
    demos, _ = parse_yaml(MERGED, "merged.yaml", ["CORRECT"])
    data = yaml.safe_load(MERGED)["demonstrations"]
    assert [d.name for d in demos] == [d["name"] for d in data] == ["a", "b", "c"]
    assert all([[a.label, a.start, a.end] for a in d.actions] == dd["actions"]
               for d, dd in zip(demos, data))
    with pytest.raises(InputError, match="line 2, field 'demonstrations.0.'|expected a mapping or list"):
        parse_yaml("demonstrations:\n  - {<<: 5, name: a, actions: [[A, 0, 1]]}\n", "m.yaml", [])


@pytest.mark.parametrize("options,says", [
    ({"max_time": math.nan}, "max_time must be a finite number of seconds > 0, got nan"),
    ({"max_time": math.inf}, "max_time must be a finite number of seconds > 0, got inf"),
    ({"hz": math.inf}, "hz must be a finite number > 0, got inf"),
])
def test_a_run_is_bounded(options, says):
    """`tcg_bt.bt.run` of a tree that never ends (here: its clock is not the run's) ran for ever
    with max_time NaN or inf, and with hz inf (the clock never advanced)."""
    from tcg_bt import SimClock
    from tcg_bt.bt import generic_tree, run
    model = load_model(MODEL)
    with pytest.raises(ValueError) as info:
        run(generic_tree(model, SimClock()), SimClock(), **options)
    assert says in str(info.value)


def test_a_file_name_that_is_not_utf8_is_printed_escaped_with_a_strict_stdout(tmp_path):
    """`replay M DIR` with `x\\xff.txt` under PYTHONIOENCODING=utf-8 (strict): a
    UnicodeEncodeError traceback before."""
    import os
    import subprocess
    import sys
    src = HERE.parents[2] / "tcg_bt" / "data" / "packaging" / "validation"
    folder = tmp_path / "nu"
    folder.mkdir()
    (folder / os.fsdecode(b"x\xff.txt")).write_bytes(sorted(src.iterdir())[0].read_bytes())
    proc = subprocess.run([sys.executable, "-m", "tcg_bt.programs.cli", "replay", str(MODEL), str(folder)],
                          capture_output=True, timeout=120,
                          env={**os.environ, "PYTHONIOENCODING": "utf-8"})
    assert proc.returncode == 0, proc.stderr.decode()
    assert b"ok  x\\udcff: PICK" in proc.stdout
