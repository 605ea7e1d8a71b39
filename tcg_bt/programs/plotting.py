"""The figures of `tcg-bt experiments --plot` (and `--curve --plot`): matplotlib off screen,
one panel per task, one curve style per model, written as a PNG atomically."""
from __future__ import annotations

import io
from typing import Any

from ..errors import InputError
from ..files import atomic_write

# how each model is drawn (noise curves, learning curve): the TCG widest
PLOT_STYLE = {"tcg": dict(marker="o", linestyle="-", linewidth=3.0, markersize=8),
              "point": dict(marker="s", linestyle="--", linewidth=1.5, markersize=5),
              "fsm": dict(marker="^", linestyle=":", linewidth=1.5, markersize=5)}


def panels(n: int) -> tuple[Any, Any, Any]:
    """(pyplot, figure, a row of `n` axes, at least one); matplotlib is an optional
    dependency: without it, an `InputError` naming `--plot`."""
    try:
        import matplotlib
    except ImportError as exc:
        raise InputError("--plot needs matplotlib: pip install 'tcg-bt[plot]'", field="--plot") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, max(n, 1), figsize=(5 * max(n, 1), 3.8), squeeze=False)
    return plt, fig, axes[0]


def save_png(plt: Any, fig: Any, path) -> None:
    """The figure as a PNG at `path`: the old file or the new one, never half of it."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write(path, buf.getvalue(), "plot")
