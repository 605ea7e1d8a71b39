"""Allen's interval algebra with a tolerance.

`relation(x, y)` names the relation of interval x to reference interval y
("x b y": x before y), computed from the temporal distance of the paper's
equation (3). End points closer than `tol` count as equal, because times from
a ticking executive are quantised to the tick. The function is built from four
symmetric comparisons, so `relation(y, x) == CONVERSE[relation(x, y)]` always
holds and exactly one relation is returned for any pair.
"""
from __future__ import annotations

import math

RELATIONS = ("b", "bi", "m", "mi", "o", "oi", "s", "si", "d", "di", "f", "fi", "e")
NAMES = {
    "b": "before", "bi": "after", "m": "meets", "mi": "met-by",
    "o": "overlaps", "oi": "overlapped-by", "s": "starts", "si": "started-by",
    "d": "during", "di": "contains", "f": "finishes", "fi": "finished-by", "e": "equals",
}
CONVERSE = {"b": "bi", "bi": "b", "m": "mi", "mi": "m", "o": "oi", "oi": "o",
            "s": "si", "si": "s", "d": "di", "di": "d", "f": "fi", "fi": "f", "e": "e"}
# What a point-based (HMM-style) model can tell apart: the order of the start points.
POINT = {"b": "before", "m": "before", "o": "before", "fi": "before", "di": "before",
         "bi": "after", "mi": "after", "oi": "after", "d": "after", "f": "after",
         "s": "equal", "si": "equal", "e": "equal"}

# The four end-point comparisons of x to y (-1 before, 0 equal, +1 after), as in the
# paper's equation (3): start/start, start/end, end/start, end/end. Each relation is
# one sign pattern (its typical one: zero-length intervals aside). Learning picks the
# few comparisons that decide a group, so an unseen relation that agrees with a seen
# one on those generalises ("the response began before the robot's action ended").
COMPARISONS = ("se", "ss", "es", "ee")      # preference order: what is known earliest first
COMPARISON_NAMES = {"ss": "response start vs action start", "se": "response start vs action end",
                    "es": "response end vs action start", "ee": "response end vs action end"}
SIGNS = {  # relation: (ss, se, es, ee)
    "b": (-1, -1, -1, -1), "m": (-1, -1, 0, -1), "o": (-1, -1, 1, -1), "s": (0, -1, 1, -1),
    "d": (1, -1, 1, -1), "f": (1, -1, 1, 0), "e": (0, -1, 1, 0), "fi": (-1, -1, 1, 0),
    "di": (-1, -1, 1, 1), "si": (0, -1, 1, 1), "oi": (1, -1, 1, 1), "mi": (1, 0, 1, 1),
    "bi": (1, 1, 1, 1),
}
_SIGN_INDEX = {"ss": 0, "se": 1, "es": 2, "ee": 3}


def signs(rel: str, comparisons) -> tuple[int, ...] | None:
    """The relation's signs on the given comparisons; None for a value that is no relation."""
    pattern = SIGNS.get(rel)
    if pattern is None:
        return None
    return tuple(pattern[_SIGN_INDEX[c]] for c in comparisons)


# Conceptual neighbours (Freksa 1992): relations one end point's small move apart.
NEIGHBOURS = {
    "b": ("m",), "m": ("b", "o"), "o": ("m", "s", "fi"), "s": ("o", "e", "d"),
    "fi": ("o", "e", "di"), "d": ("s", "f"), "e": ("s", "fi", "f", "si"), "di": ("fi", "si"),
    "f": ("d", "e", "oi"), "si": ("e", "di", "oi"), "oi": ("f", "si", "mi"),
    "mi": ("oi", "bi"), "bi": ("mi",),
}


def nearest(rel: str, known) -> list[str]:
    """The relations of `known` closest to `rel` in the neighbourhood graph (all at one distance)."""
    if rel not in NEIGHBOURS:
        return []
    frontier, seen = [rel], {rel}
    while frontier:
        hits = [r for r in frontier if r in known]
        if hits:
            return sorted(hits)
        nxt = []
        for r in frontier:
            for n in NEIGHBOURS[r]:
                if n not in seen:
                    seen.add(n)
                    nxt.append(n)
        frontier = nxt
    return []


_INTERIOR = {(0, -1): "s", (0, 1): "si", (1, 0): "f", (-1, 0): "fi",
             (1, -1): "d", (-1, 1): "di", (-1, -1): "o", (1, 1): "oi"}


def _cmp(a: float, b: float, tol: float) -> int:
    if a == b:  # also covers inf == inf
        return 0
    diff = a - b
    if math.isnan(diff):
        return 0
    if diff > tol:
        return 1
    if diff < -tol:
        return -1
    return 0


def distance(x: tuple[float, float], y: tuple[float, float]) -> tuple[float, float, float, float]:
    """Equation (3): d(x, y) with y the temporal reference of x."""
    (sx, ex), (sy, ey) = x, y
    return (sx - sy, ex - ey, sx - ey, ex - sy)


def relation(x: tuple[float, float], y: tuple[float, float], tol: float = 0.0) -> str:
    """The Allen relation of x to y; `end` may be `math.inf` for an interval still going on."""
    (sx, ex), (sy, ey) = x, y
    return _signs_relation(_cmp(sx, sy, tol), _cmp(ex, ey, tol), _cmp(sx, ey, tol), _cmp(ex, sy, tol))


def _signs_relation(c_ss: int, c_ee: int, c_se: int, c_es: int) -> str:
    """`relation`'s decision from its four comparisons."""
    if c_ss == 0 and c_ee == 0:
        return "e"
    if c_es < 0:
        return "b"
    if c_se > 0:
        return "bi"
    if c_es == 0 and c_se == 0:  # both intervals within tolerance of a point
        first = c_ss if c_ss != 0 else c_ee
        return "m" if first < 0 else "mi"
    if c_es == 0:
        return "m"
    if c_se == 0:
        return "mi"
    return _INTERIOR[(c_ss, c_ee)]


# every sign pattern (c_ss, c_ee, c_se, c_es) -> its relation: one look-up on the hot paths
_BY_SIGNS = {(a, b, c, d): _signs_relation(a, b, c, d)
             for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) for d in (-1, 0, 1)}


def relation_of(sx: float, ex: float, sy: float, ey: float, tol: float = 0.0) -> str:
    """`relation((sx, ex), (sy, ey), tol)` without the tuples and the calls: what learning
    counts and the policy decides with, once per decision (the same answer for any input)."""
    if not tol >= 0:
        return relation((sx, ex), (sy, ey), tol)
    ntol = -tol
    # as `_cmp` with tol >= 0: equal end points (inf == inf included) and NaN give 0
    d = sx - sy
    c_ss = 1 if d > tol else -1 if d < ntol else 0
    d = ex - ey
    c_ee = 1 if d > tol else -1 if d < ntol else 0
    d = sx - ey
    c_se = 1 if d > tol else -1 if d < ntol else 0
    d = ex - sy
    c_es = 1 if d > tol else -1 if d < ntol else 0
    return _BY_SIGNS[(c_ss, c_ee, c_se, c_es)]
