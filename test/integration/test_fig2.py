"""`skid-monitor fig2` writes the Fig. 2 panels a–f and the V_Xstab curves as real images."""

from __future__ import annotations

import numpy as np
import pytest

from skid_monitor.cli import main

NAMES = [f"fig2{c}.png" for c in "abcdef"] + ["fig2.png", "v_xstab.png"]


def _image(path):
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return mpimg.imread(path)


@pytest.fixture(scope="module")
def corrected(tmp_path_factory):
    """One run with the defaults: its directory and what it printed."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("fig2") / "figs"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["fig2", "--out", str(out)]) == 0
    return out, buf.getvalue()


def test_fig2_writes_all_panels(corrected):
    out, printed = corrected
    assert sorted(printed.split()) == sorted(str(out / n) for n in NAMES)
    for name in NAMES:
        img = _image(out / name)
        h, w = img.shape[:2]
        assert h >= 300 and w >= 400, name
        rgb = img[..., :3]
        ink = np.mean(np.any(rgb < 0.9, axis=-1))  # share of non-white pixels: curves, axes, text
        assert 0.01 < ink < 0.6, (name, ink)
        assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 20, name  # several colours, not a blank frame


def test_fig2_printed_equations_draw_other_curves(corrected, tmp_path):
    a, _ = corrected
    b = tmp_path / "p"
    assert main(["fig2", "--out", str(b), "--equations", "printed"]) == 0
    differs = [n for n in NAMES if (a / n).read_bytes() != (b / n).read_bytes()]
    assert "fig2f.png" in differs and "v_xstab.png" in differs


@pytest.mark.parametrize("argv", [["--phi", "-1"], ["--phi", "nan"], ["--params", "/nonexistent.yaml"]])
def test_fig2_bad_options_are_one_line_errors(tmp_path, capsys, argv):
    assert main(["fig2", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("skid-monitor fig2: error:") and "\n" not in err
    assert not list(tmp_path.glob("*.png"))
