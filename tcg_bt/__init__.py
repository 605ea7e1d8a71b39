"""tcg-bt: Temporal Context Graphs (learned from timed demonstrations) inside py_trees.

The pipeline, one module each: demonstrations -> learning -> model -> policy -> bt -> ros.
`__all__` below is the public API of the top level; `tcg_bt.bt` (behaviours, trees,
the tick loop), `tcg_bt.testing` (CI helper), `tcg_bt.tasks` (task vocabulary) and
`tcg_bt.ros` have their own.
"""
from .clock import SimClock, WallClock
from .demonstrations import Action, Demonstration, read_demonstrations
from .errors import InputError, ModelError, TCGError
from .learning import learn
from .model import TCGModel
from .model import load as load_model
from .model import save as save_model
from .observation import Observation
from .policy import Decision, PolicySelector
from .protocols import Clock, Executor, Human

# `load` and `save` are the same functions under their module names (kept: users import them)
load, save = load_model, save_model

__all__ = ["Action", "Clock", "Decision", "Demonstration", "Executor", "Human", "InputError",
           "ModelError", "Observation", "PolicySelector", "SimClock", "TCGError", "TCGModel",
           "WallClock", "learn", "load_model", "read_demonstrations", "save_model"]
__version__ = "0.1.0"
