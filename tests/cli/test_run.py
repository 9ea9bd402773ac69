"""``granflow run`` from the command line: the files it writes, its options, and clean
errors for bad configs and overrides."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from granflow import Config
from granflow.cli import app

SUMMARY_KEYS = (
    "collisions",
    "wall_collisions",
    "events",
    "time",
    "wall_seconds",
    "collisions_per_second",
    "seed",
)


def cli(*args: str):
    return CliRunner().invoke(app, list(args))


def output_of(result) -> str:
    text = result.output or ""
    try:
        text += result.stderr or ""
    except ValueError:  # stderr not captured separately
        pass
    return text


def test_cli_run_writes_config_and_summary(tmp_path):
    out = tmp_path / "out"
    res = cli("run", "--collisions", "2000", "--out", str(out), "--quiet")
    assert res.exit_code == 0, output_of(res) + repr(res.exception)
    cfg = Config.load(out / "config.toml")
    assert cfg == Config().updated(run={"collisions": 2000})
    summary = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in summary, key
    assert summary["collisions"] >= 2000
    assert summary["seed"] == 1
    assert summary["time"] > 0
    assert summary["events"] >= summary["collisions"] >= summary["wall_collisions"] > 0
    assert summary["collisions_per_second"] > 0


def test_cli_run_with_a_config_file_and_seed(tmp_path):
    src = tmp_path / "case.toml"
    # (sample often: a short run may not last one default sample interval)
    src.write_text(
        Config(
            system={"angle": 20.0}, initial={"rows": 5}, measure={"sample_interval": 0.001}
        ).to_toml()
    )
    out = tmp_path / "out"
    res = cli("run", str(src), "--collisions", "1000", "--seed", "9", "--out", str(out), "-q")
    assert res.exit_code == 0, output_of(res) + repr(res.exception)
    cfg = Config.load(out / "config.toml")
    assert cfg.seed == 9 and cfg.system.angle == 20.0 and cfg.initial.rows == 5
    assert json.loads((out / "summary.json").read_text())["seed"] == 9


def test_cli_time_limited_run_writes_a_config_that_loads_back(tmp_path):
    out = tmp_path / "out"
    res = cli("run", "--time", "1.0", "--out", str(out), "-q")
    assert res.exit_code == 0, output_of(res) + repr(res.exception)
    cfg = Config.load(out / "config.toml")
    assert cfg.run.time == 1.0
    assert cfg.run.collisions is None  # the written config must describe the same run


@pytest.mark.parametrize(
    "text, words",
    [
        ("[collisions]\nrestitution = 1.5\n", ["collisions.restitution", "1.5"]),
        ("[system]\nangle = 95.0\n", ["system.angle", "95"]),
        ("[system]\nangel = 30.0\n", ["system.angel", "unknown"]),
        ("[initial]\ncolumns = 6\n", ["initial", "10x6"]),
        ("seed = \n", ["TOML"]),
    ],
)
def test_cli_bad_config_exits_cleanly(tmp_path, text, words):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    res = cli("run", str(p), "--out", str(out))
    assert res.exit_code != 0
    assert isinstance(res.exception, SystemExit)  # a clean exit, not a crash
    msg = output_of(res)
    for w in words:
        assert w in msg, (w, msg)
    assert "Traceback" not in msg
    assert not (out / "summary.json").exists()


def test_cli_missing_config_and_bad_override(tmp_path):
    res = cli("run", str(tmp_path / "nothere.toml"), "--out", str(tmp_path / "o"))
    assert res.exit_code != 0 and "nothere.toml" in output_of(res)
    assert "Traceback" not in output_of(res)
    res = cli("run", "--collisions", "-5", "--out", str(tmp_path / "o"))
    assert res.exit_code != 0 and "run.collisions" in output_of(res)
    assert "Traceback" not in output_of(res)
