"""The toy problem of the paper's Fig. 2, built from its description."""
from tcg_bt.demonstrations import Action as A
from tcg_bt.demonstrations import Demonstration as D


def fig2_demos():
    # d1: after the second A, an x that *finishes* A leads to B; then B, B by timeout.
    d1 = D("d1", [A("A", 0, 2), A("x", 1.5, 3, True), A("A", 4, 6), A("x", 5, 6, True),
                  A("B", 7, 9), A("B", 10, 12)])
    # d2: after the second A, an x that comes *after* A leads to C.
    d2 = D("d2", [A("A", 0, 2), A("x", 3, 3.5, True), A("A", 4.5, 6.5), A("x", 7, 7.5, True),
                  A("C", 8.5, 10)])
    return [d1, d2]
