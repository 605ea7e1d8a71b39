"""Moved to `tcg_bt.programs.soak` (a program, not library); this name keeps working."""
from .programs.soak import SoakReport, run_soak  # noqa: F401

__all__ = ["SoakReport", "run_soak"]
