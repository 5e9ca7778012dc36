"""The animation of a run: the drawn arm is the simulated one, files are whole or absent."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

from cobot_design.simulation import simulate
from cobot_design.simulation.animation import (
    MAX_FRAMES,
    animate,
    joint_positions,
    link_lengths,
    save_animation,
)

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def run():
    return simulate("circle", "velocity-ratio", "leader", t_f=1.0, settings="prototype")


@pytest.mark.parametrize("links", [2, 3])
def test_the_drawn_end_effector_is_the_simulated_one(links):
    from cobot_design.params import example_chain

    params = None if links == 2 else example_chain(links)
    r = simulate("ellipse", "velocity-ratio", "leader", t_f=0.5, params=params)
    P = joint_positions(r.q, link_lengths(r))
    assert P.shape == (r.t.size, links + 1, 2)
    np.testing.assert_allclose(P[:, 0], 0.0)
    np.testing.assert_allclose(P[:, -1], r.X, atol=1e-12)  # forward kinematics, m


def test_a_gif_holds_one_frame_per_played_step(run, tmp_path):
    from PIL import Image

    out = save_animation(run, tmp_path / "a.gif", fps=10, speed=0.5)
    with Image.open(out) as im:
        assert im.n_frames == 21  # 1 s played at 0.5 x: 2 s at 10 fps, both ends
        assert im.size[0] > 300
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]  # no temporary left


def test_bad_requests_are_refused_naming_them(run, tmp_path, monkeypatch):
    with pytest.raises(ValueError, match=r"must end in \.gif or \.mp4"):
        save_animation(run, tmp_path / "a.avi")
    with pytest.raises(ValueError, match="fps must be"):
        save_animation(run, tmp_path / "a.gif", fps=0)
    with pytest.raises(ValueError, match="speed must be"):
        animate(run, speed=float("nan"))
    with pytest.raises(ValueError, match=f"at most {MAX_FRAMES}"):
        animate(run, fps=10_000)
    import cobot_design.simulation.animation as mod

    monkeypatch.setattr(mod.shutil, "which", lambda name: None)
    with pytest.raises(ValueError, match="MP4 needs ffmpeg"):
        save_animation(run, tmp_path / "a.mp4")
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_kept_when_writing_fails(run, tmp_path, monkeypatch):
    from matplotlib.animation import PillowWriter

    target = tmp_path / "a.gif"
    target.write_bytes(b"previous")

    def broken(self, *a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(PillowWriter, "finish", broken)  # the file's write fails
    with pytest.raises(OSError):
        save_animation(run, target, fps=5)
    assert target.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]


def test_simulate_cli_writes_the_animation(tmp_path, capsys):
    from cobot_design.cli import main

    out = tmp_path / "out"
    args = ["simulate", "--t-f", "0.5", "--no-plots", "--animate", "--out", str(out)]
    assert main(args) == 0
    assert (out / "animation.gif").is_file()
    assert f"wrote {out / 'animation.gif'}" in capsys.readouterr().out
    assert main([*args[:-1], str(tmp_path / "o2"), "--animate-speed", "-1"]) == 2


def test_the_frame_text_stays_inside_the_figure(run):
    # the arm's title ("t = 1.00 s   progress 3.3 %   path error ...") was wider than
    # its equal-aspect axes and ran off the figure's left edge ("= 1.00 s ...")
    import matplotlib.pyplot as plt

    import cobot_design.simulation.animation as mod

    fig, draw, n = mod._build(run, 5.0, 1.0)  # what animate() plays, without a player
    try:
        renderer = fig.canvas.get_renderer()
        for j in (0, n - 1):
            draw(j)
            for ax in fig.axes:
                box = ax.title.get_window_extent(renderer)
                assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1, ax.get_title()
    finally:
        plt.close(fig)


def test_the_arm_panel_frames_the_whole_path_and_the_arm(run):
    """A run that stopped early was framed on the part of the path it reached (6 %)."""
    import matplotlib.pyplot as plt

    import cobot_design.simulation.animation as mod
    from cobot_design.simulation.run import resolve_path

    _, path_xy = resolve_path("circle").dense(801)
    P = joint_positions(run.q, link_lengths(run))
    fig, _, _ = mod._build(run, 5.0, 1.0)
    try:
        ax = fig.axes[0]
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        for pts in (path_xy, P.reshape(-1, 2)):
            assert x0 <= pts[:, 0].min() and pts[:, 0].max() <= x1
            assert y0 <= pts[:, 1].min() and pts[:, 1].max() <= y1
    finally:
        plt.close(fig)
