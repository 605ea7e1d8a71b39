"""tcg-bt: Temporal Context Graphs (learned from timed demonstrations) inside py_trees.

The pipeline, one module each: demonstrations -> learning -> model -> policy -> bt -> ros.
`__all__` below is the public API of the top level; `tcg_bt.bt` (behaviours, trees,
the tick loop), `tcg_bt.testing` (CI helper), `tcg_bt.tasks` (task vocabulary) and
`tcg_bt.ros` have their own.

The names are imported when first used (PEP 562), so that a program that needs one part
(`tcg-bt learn` needs neither the policy nor the protocols) does not start by loading all of
them; `from tcg_bt import learn` and `tcg_bt.learn` work as ever.
"""
import importlib as _importlib

# each public name: (the module it lives in, its name there)
_WHERE = {"SimClock": ("clock", "SimClock"), "WallClock": ("clock", "WallClock"),
          "Action": ("demonstrations", "Action"), "Demonstration": ("demonstrations", "Demonstration"),
          "read_demonstrations": ("demonstrations", "read_demonstrations"),
          "InputError": ("errors", "InputError"), "ModelError": ("errors", "ModelError"),
          "TCGError": ("errors", "TCGError"), "learn": ("learning", "learn"),
          "TCGModel": ("model", "TCGModel"), "load_model": ("model", "load"),
          "save_model": ("model", "save"), "Observation": ("observation", "Observation"),
          "Decision": ("policy", "Decision"), "PolicySelector": ("policy", "PolicySelector"),
          "Clock": ("protocols", "Clock"), "Executor": ("protocols", "Executor"),
          "Human": ("protocols", "Human")}

__all__ = ["Action", "Clock", "Decision", "Demonstration", "Executor", "Human", "InputError",
           "ModelError", "Observation", "PolicySelector", "SimClock", "TCGError", "TCGModel",
           "WallClock", "learn", "load_model", "read_demonstrations", "save_model"]
__version__ = "0.1.0"


def __getattr__(name: str):
    """A public name, or a module of the package (`tcg_bt.policy` after `import tcg_bt`), on
    first use; it is then an attribute like any other."""
    where = _WHERE.get(name)
    if where is not None:
        value = getattr(_importlib.import_module(f".{where[0]}", __name__), where[1])
    elif name.startswith("_"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    else:
        try:
            value = _importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
