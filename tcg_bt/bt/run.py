"""Kept so `from tcg_bt.bt.run import ...` keeps working: the five jobs it did live apart now.

- the tick loop: `tcg_bt.bt.loop` (`run`, `RunResult`, `find_selector`, `setup_tree`);
- tree loading: `tcg_bt.bt.loading` (`load_tree`, `task_of`, `generic_tree`);
- default models: `tcg_bt.bt.defaults` (`default_model`);
- replay through a tree: `tcg_bt.bt.replay_tree` (`replay_tree`);
- the `tcg-bt run` command: `tcg_bt.programs.run` (`run_command`, `format_actions`).
"""
from typing import Any

from .defaults import default_model
from .loading import _build_tree, _module, generic_tree, load_tree, task_of  # noqa: F401
from .loop import RunResult, find_selector, run, setup_tree
from .replay_tree import replay_tree

__all__ = ["RunResult", "default_model", "find_selector", "format_actions", "generic_tree",
           "human_for", "load_tree", "replay_tree", "run", "run_command", "setup_tree", "task_of"]


def __getattr__(name: str) -> Any:
    """The command's parts (a program) and the simulated humans' factory load when asked for."""
    import importlib
    if name in ("run_command", "format_actions"):
        return getattr(importlib.import_module("tcg_bt.programs.run"), name)
    if name == "human_for":
        return importlib.import_module("tcg_bt.programs.run").simulated_human
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
