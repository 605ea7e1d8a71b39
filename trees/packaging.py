"""The packaging tree (Sawyer); the shipped copy is `tcg_bt.bt.trees.packaging`.

`tcg-bt run trees/packaging.py` (or just `tcg-bt run packaging`).
"""
from tcg_bt.bt.trees.packaging import ACTIONS, TASK, build, robot  # noqa: F401
