"""`python -m tcg_bt.ros.topic`: kept because the README documents it; the program is
`tcg_bt.programs.topic`."""
import sys

from ..programs.topic import main  # noqa: F401

if __name__ == "__main__":
    sys.exit(main())
