"""The shipped tasks' models: `tcg_bt/models/TASK.yaml`, installed with the package.

A task without a shipped model (say, one registered in `tcg_bt.tasks` later) is
learned once from its training set in `tcg_bt/data/TASK/train`, if there is one.
"""
from __future__ import annotations

import functools
from pathlib import Path

from ..errors import InputError
from ..model import TCGModel, load
from ..tasks import TRANSITIONS

PACKAGE = Path(__file__).resolve().parents[1]
MODELS = PACKAGE / "models"


@functools.lru_cache(maxsize=None)
def default_model(task: str) -> TCGModel:
    """The task's shipped model if there is one, else learned now from its shipped training set."""
    path = MODELS / f"{task}.yaml"
    if path.exists():
        return load(path)
    train = PACKAGE / "data" / task / "train"
    if task not in TRANSITIONS or not train.is_dir():
        raise InputError(f"no shipped model for task {task!r}: give --model", field="--model")
    from ..demonstrations import read_demonstrations
    from ..learning import learn
    return learn(*read_demonstrations([train], TRANSITIONS[task]))
