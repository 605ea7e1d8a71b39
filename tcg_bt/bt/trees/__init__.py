"""The shipped task trees: `object_naming` (NAO) and `packaging` (Sawyer), in Python and XML.

Each module has ``TASK`` and ``build(model, clock, human=None, seed=0, executor=None)``:
without a human it is the robot's tree (a TCGSelector over the robot-action
leaves), with one it runs the simulated human in parallel, for CI and `tcg-bt run`.
"""
from pathlib import Path

HERE = Path(__file__).parent
NAMES = ("object_naming", "packaging")   # tasks with a tree module here (see tcg_bt.tasks)


def xml_path(name: str) -> Path:
    return HERE / f"{name}.xml"
