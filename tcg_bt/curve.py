"""Old import path of the curve program, which now lives in `tcg_bt.programs.curve`.

`import tcg_bt.curve` keeps working and gives that very module (not a copy), so patching an
attribute here patches the program itself.
"""
import sys

from .programs import curve as _curve

sys.modules[__name__] = _curve
