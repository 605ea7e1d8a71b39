"""`python -m tcg_bt.ros.stress`: kept because the README documents it; the program is
`tcg_bt.programs.ros_stress`."""
import sys

from ..programs.ros_stress import *  # noqa: F401,F403
from ..programs.ros_stress import main

if __name__ == "__main__":
    sys.exit(main())
