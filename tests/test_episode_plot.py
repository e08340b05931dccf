"""The episode picture: it runs the harness's episode and writes a PNG whose timeline matches the metric."""

from __future__ import annotations

import numpy as np
from PIL import Image

from agents.harness import episode_plot


def test_plot_episode_writes_the_in_view_fraction(tmp_path, capsys):
    out = tmp_path / "ep.png"
    assert (
        episode_plot.main(["--policy", "gl_sliding", "--env-id", "UAVTrack-v0", "--seed", "1000000", "--out", str(out)])
        == 0
    )
    line = capsys.readouterr().out
    assert "in view" in line and "end " in line
    img = np.asarray(Image.open(out))
    assert img.shape[0] > 400 and img.shape[1] > 1000
    # the map draws the in-view stretches in tab:blue (31, 119, 180)
    assert np.any(np.all(np.abs(img[..., :3].astype(int) - (31, 119, 180)) < 8, axis=-1))
