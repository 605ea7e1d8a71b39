"""tcg-bt: Temporal Context Graphs (learned from timed demonstrations) inside py_trees."""
from .clock import SimClock, WallClock
from .demonstrations import Action, Demonstration, read_demonstrations
from .errors import InputError, ModelError, TCGError
from .learning import learn
from .model import TCGModel, load, save
from .observation import Observation
from .policy import Decision, PolicySelector

load_model = load
save_model = save

__all__ = ["Action", "Decision", "Demonstration", "InputError", "ModelError", "Observation",
           "PolicySelector", "SimClock", "TCGError", "TCGModel", "WallClock", "learn",
           "load", "load_model", "read_demonstrations", "save", "save_model"]
__version__ = "0.1.0"
