"""`python -m tcg_bt.ros --model MODEL [--tree TREE] [--lifecycle] [--ros-args ...]`: see
`tcg_bt.ros.node`."""
import sys

from .main import main

if __name__ == "__main__":
    sys.exit(main())
