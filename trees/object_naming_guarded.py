"""Object naming with `TCGGuard`s in a user-shaped tree; see `tcg_bt.bt.trees.object_naming_guarded`."""
from tcg_bt.bt.trees.object_naming_guarded import TASK, build, robot  # noqa: F401
