"""The `--plot` figures (`tcg_bt.programs.plotting`): a PNG written whole, or a clear error
without matplotlib."""
import sys

import pytest

from tcg_bt.errors import InputError
from tcg_bt.programs.plotting import PLOT_STYLE, panels, save_png


def test_panels_and_a_png_written_whole(tmp_path):
    pytest.importorskip("matplotlib")
    plt, fig, axes = panels(0)                  # no task: still one panel
    assert len(axes) == 1
    axes[0].plot([0, 1], [0, 1], **PLOT_STYLE["tcg"])
    save_png(plt, fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_matplotlib_the_error_names_the_option(monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)   # import fails
    with pytest.raises(InputError) as err:
        panels(3)
    assert err.value.field == "--plot" and "pip install 'tcg-bt[plot]'" in err.value.reason
