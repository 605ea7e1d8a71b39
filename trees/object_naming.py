"""The object-naming tree (NAO); the shipped copy is `tcg_bt.bt.trees.object_naming`.

`tcg-bt run trees/object_naming.py` (or just `tcg-bt run object_naming`).
"""
from tcg_bt.bt.trees.object_naming import ACTIONS, TASK, build, robot  # noqa: F401
