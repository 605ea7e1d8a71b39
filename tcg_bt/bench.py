"""Old import path of the benchmark program, which now lives in `tcg_bt.programs.bench`.

`from tcg_bt import bench` and `import tcg_bt.bench` keep working and give that very
module (not a copy), so patching an attribute here patches the program itself.
"""
import sys

from .programs import bench as _bench

sys.modules[__name__] = _bench
