"""Old import path of the experiments program, which now lives in `tcg_bt.programs.experiments`.

`import tcg_bt.experiments` keeps working and gives that very module (not a copy), so patching an
attribute here patches the program itself.
"""
import sys

from .programs import experiments as _experiments

sys.modules[__name__] = _experiments
