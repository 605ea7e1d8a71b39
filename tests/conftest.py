import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# Nothing in /tmp: temporary files of the tests and of the processes they start (ROS logs
# included) go to a git-ignored folder of the checkout, removed when the session ends.
# pytest's own tmp_path lives in .pytest-tmp (--basetemp in pyproject.toml).
TMP = ROOT / ".tmp"
TMP.mkdir(exist_ok=True)
os.environ["TMPDIR"] = str(TMP)
tempfile.tempdir = None
# at exit, after every other exit handler (multiprocessing's removes its own folder there)
atexit.register(shutil.rmtree, TMP, True)


@pytest.fixture(autouse=True)
def _clear_blackboard():
    """py_trees' blackboard is global: every test starts with an empty one."""
    try:
        import py_trees
        py_trees.blackboard.Blackboard.enable_activity_stream(maximum_size=0)
        py_trees.blackboard.Blackboard.clear()
        py_trees.blackboard.Blackboard.disable_activity_stream()
    except Exception:
        pass
    yield


# --- the models most tests decide with: learned once per test module --------------------------

@pytest.fixture(scope="module")
def naming():
    """The object-naming TCG of 123 simulated demonstrations (the paper's training size)."""
    from sim_humans import generate
    from sim_humans.operator import TRANSITIONS
    from tcg_bt import learn
    return learn(generate("object_naming", 123, seed=1), TRANSITIONS["object_naming"])


@pytest.fixture(scope="module")
def naming_sets():
    """Object naming by a human who varies (`tests.sessions.VARIED_NAMING`): 100 training
    demonstrations and 40 held out."""
    from sim_humans.operator import generate
    from tests.sessions import VARIED_NAMING
    demos = generate("object_naming", 140, 5, **VARIED_NAMING)
    return demos[:100], demos[100:]


@pytest.fixture(scope="module")
def packaging():
    """The packaging TCG of 30 simulated demonstrations."""
    from sim_humans import generate
    from sim_humans.operator import TRANSITIONS
    from tcg_bt import learn
    return learn(generate("packaging", 30, seed=1), TRANSITIONS["packaging"])
