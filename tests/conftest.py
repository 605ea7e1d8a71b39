import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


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
