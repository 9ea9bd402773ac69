"""granflow info / snapshot / movie / resume on run directories (in-process CLI)."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from granflow import Config, Periodic
from granflow import runner as R
from granflow.cli import app
from granflow.plots.movie import ffmpeg_executable, render_movie
from granflow.plots.snapshot import load_frame, snapshot_figure

CLI = CliRunner()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    cfg = Config(run={"collisions": 8000}, output={"trajectory_interval": 0.25})
    R.execute(cfg, d, measure=False)
    return d


def _invoke(*args):
    return CLI.invoke(app, [str(a) for a in args])


def test_info(run_dir):
    r = _invoke("info", run_dir)
    assert r.exit_code == 0, r.output
    assert "chute at 30.0 deg" in r.output and "40 disks" in r.output
    assert "status      complete" in r.output
    assert "8,000 collisions" in r.output and "100.0%" in r.output
    assert "trajectory.gsd" in r.output
    j = json.loads(_invoke("info", run_dir, "--json").output)
    assert j["case"]["n_particles"] == 40 and j["progress"]["fraction"] == 1.0
    assert j["checkpoint"]["complete"] is True


def test_info_of_broken_and_empty_dirs(tmp_path, run_dir):
    d = tmp_path / "broken"
    d.mkdir()
    (d / "config.toml").write_text((run_dir / "config.toml").read_text())
    (d / "checkpoint.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    r = _invoke("info", d)
    assert r.exit_code == 0
    assert "problem" in r.output and "checkpoint.h5" in r.output
    assert "not started" in r.output
    r = _invoke("info", tmp_path / "nowhere")
    assert r.exit_code == 2 and "no such run directory" in r.output


def test_snapshot_png_and_svg(run_dir, tmp_path):
    r = _invoke("snapshot", run_dir, "-o", tmp_path / "snap", "--dpi", 60)
    assert r.exit_code == 0, r.output
    png = (tmp_path / "snap.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "snap.svg").read_bytes()[:500]
    r = _invoke(
        "snapshot",
        run_dir,
        "-c",
        "spin",
        "--source",
        "trajectory",
        "--frame",
        0,
        "-o",
        tmp_path / "first.png",
        "--dpi",
        50,
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "first.png").exists() and not (tmp_path / "first.svg").exists()
    r = _invoke("snapshot", run_dir, "-c", "colour")
    assert r.exit_code == 1 and "color_by" in r.output


def test_snapshot_figure_draws_images_and_floor(run_dir):
    frame = load_frame(run_dir)  # the checkpoint: it is the latest
    assert frame.collisions == 8000
    fig = snapshot_figure(frame, "speed")
    ax = fig.axes[0]
    assert ax.get_xlim() == (0.0, frame.lx) and ax.get_ylim()[0] < 0  # floor below y = 0
    (disks,) = ax.collections
    assert len(disks.get_paths()) >= frame.n  # periodic images add disks at the edges
    assert ax.get_ylabel() == "$y/R$" and len(fig.axes) == 2  # + colourbar


def test_movie_gif(run_dir, tmp_path):
    r = _invoke("movie", run_dir, "-o", tmp_path / "m.gif", "--max-frames", 3, "--dpi", 40)
    assert r.exit_code == 0, r.output
    import imageio.v3 as iio

    assert iio.imread(tmp_path / "m.gif").shape[0] == 3


def test_movie_mp4(run_dir, tmp_path):
    if ffmpeg_executable() is None:
        pytest.skip("no ffmpeg")
    out = render_movie(
        run_dir / "trajectory.gsd",
        tmp_path / "m.mp4",
        color_by="spin",
        stride=2,
        max_frames=3,
        dpi=40,
    )
    import imageio_ffmpeg

    nframes, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert nframes == 3


def test_movie_needs_a_trajectory(tmp_path):
    R.execute(Config(run={"collisions": 500}), tmp_path, measure=False)
    r = _invoke("movie", tmp_path)
    assert r.exit_code == 1 and "trajectory" in r.output


class Crash:
    wants_log = False

    def __init__(self) -> None:
        self.trigger = Periodic(0.7)

    def fire(self, sim) -> None:
        raise RuntimeError("crash")


def test_resume_cli(tmp_path):
    cfg = Config(run={"collisions": 20_000}, output={"checkpoint_time": 0.5})
    with pytest.raises(RuntimeError, match="crash"):
        R.execute(cfg, tmp_path, measure=False, observers=[Crash()])
    other = tmp_path / "other.toml"
    other.write_text(cfg.updated(collisions={"restitution": 0.5}).to_toml())
    r = _invoke("resume", tmp_path, "--config", other, "-q")
    assert r.exit_code == 1 and "different configuration" in r.output
    assert "Traceback" not in r.output
    r = _invoke("resume", tmp_path, "-q")  # without the crashing observer: to the end
    assert r.exit_code == 0, r.output
    assert "20,000" in r.output
    r = _invoke("resume", tmp_path, "-q")
    assert r.exit_code == 0 and "already complete" in r.output
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "checkpoint.h5").write_text("garbage")
    r = _invoke("resume", bad, "-q")
    assert r.exit_code == 1 and "checkpoint.h5" in r.output and "HDF5" in r.output
