"""Bad input is refused before any work starts: a message naming the field, the value and
what is allowed, a non-zero exit, no traceback and no run directory (issue 15, "Tracebacks
a user still sees"). Every shipped example config stays valid under these rules."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

import granflow.cli as cli
from granflow import Config, ConfigError, Simulation
from granflow import config as C
from granflow.cli import app
from granflow.simulation import SimulationError
from granflow.sweep import Sweep
from granflow.sweep.spec import MAX_POINTS, SweepError

CLI = CliRunner()
REPO = Path(__file__).resolve().parents[1]


def _invoke(*args):
    return CLI.invoke(app, [str(a) for a in args])


def _refused(r, *words: str, code: int = 2) -> str:
    """``r`` exited with ``code``, its message holds ``words`` and no traceback."""
    out = r.output
    assert r.exit_code == code, out
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in out, out
    for w in words:
        assert w in out, (w, out)
    return out


def _toml(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --------------------------------------------------------------------------- how long a run runs
def test_a_run_with_no_collision_limit_and_no_time_limit_is_refused_as_endless(tmp_path):
    cfg = _toml(tmp_path, '[run]\ncollisions = "none"\n')
    out = tmp_path / "out"
    msg = _refused(
        _invoke("run", cfg, "--out", out, "-q"), "run.collisions", "never end", "run.time"
    )
    assert "error.txt" not in msg
    assert not out.exists()  # refused before any work: no run directory
    with pytest.raises(ConfigError, match="never end"):
        Config(run={"collisions": None})
    # a time limit, or the averaging window, bounds the run
    assert Config(run={"collisions": None, "time": 5.0}).run.time == 5.0
    assert Config(run={"collisions": None}, measure={"average_collisions": 1000})


def test_an_unmeasured_run_bounded_only_by_the_averaging_window_is_refused(tmp_path):
    from granflow.runner import execute

    cfg = Config(run={"collisions": None}, measure={"average_collisions": 1000})
    with pytest.raises(ConfigError, match="never end"):
        execute(cfg, tmp_path / "out", measure=False, handle_signals=False)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("section", ["[run]\ncollisions = 0\n", "[run]\ntime = 0.0\n"])
def test_an_empty_run_is_refused_not_reported_as_a_jammed_flow(tmp_path, section):
    cfg = _toml(tmp_path, section)
    out = tmp_path / "out"
    msg = _refused(_invoke("run", cfg, "--out", out, "-q"), "run.")
    assert "jammed" not in msg and ("greater than or equal to 1" in msg or "greater than 0" in msg)
    assert not out.exists()
    msg = _refused(_invoke("run", "--collisions", 0, "--out", out, "-q"), "run.collisions")
    assert "jammed" not in msg


# --------------------------------------------------------------------------- config files
def test_a_binary_config_file_is_refused_as_not_toml_text(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(bytes(range(128, 256)) * 2)
    _refused(_invoke("run", p, "--out", tmp_path / "out"), "bin.toml", "not a TOML text file")
    with pytest.raises(ConfigError, match="not a TOML text file"):
        Config.load(p)
    _refused(
        _invoke("sweep", p, "--out", tmp_path / "sw", "--dry-run"),
        "bin.toml",
        "not a TOML text file",
    )


def test_a_config_path_that_is_a_directory_is_called_a_directory(tmp_path):
    msg = _refused(_invoke("run", tmp_path, "--out", tmp_path / "out"), "is a directory")
    assert "does not exist" not in msg
    msg = _refused(
        _invoke("sweep", tmp_path, "--out", tmp_path / "sw", "--dry-run"), "is a directory"
    )
    assert "does not exist" not in msg
    _refused(_invoke("run", tmp_path / "nothere.toml"), "does not exist")


# --------------------------------------------------------------------------- system size
def test_a_system_of_a_billion_disks_is_refused_before_allocating(tmp_path):
    cfg = _toml(tmp_path, "[initial]\nrows = 1000000000\n")
    out = tmp_path / "out"
    t0 = time.perf_counter()
    _refused(
        _invoke("run", cfg, "--out", out, "-q"),
        "initial",
        "4,000,000,000 disks",
        f"{C.MAX_PARTICLES:,d}",
    )
    assert time.perf_counter() - t0 < 10 and not out.exists()


def test_a_domain_far_larger_than_its_disks_need_is_refused():
    with pytest.raises(ConfigError, match="cells of the neighbour grid"):
        Config(
            system={"kind": "box", "length": 1e7, "height": 1e7}, initial={"rows": 2, "columns": 2}
        )
    with pytest.raises(ConfigError, match="cells of the neighbour grid"):
        Config(system={"length": 1e12})


def test_a_system_larger_than_the_machine_memory_is_refused_before_allocating(
    monkeypatch, tmp_path
):
    cfg = Config(initial={"rows": 100, "columns": 4})
    est = cfg.memory_estimate()
    assert 100 * 4 * C.BYTES_PER_PARTICLE < est < 1e9
    monkeypatch.setattr(C, "physical_memory", lambda: cfg.memory_estimate(False) // 2)
    with pytest.raises(ConfigError, match="more than this machine has"):
        Simulation(cfg)
    monkeypatch.setattr(C, "physical_memory", lambda: est // 2)
    p = _toml(tmp_path, cfg.to_toml())
    out = tmp_path / "out"
    _refused(
        _invoke("run", p, "--out", out, "-q"), "GB of memory", "400 disks", "measure.strip_width"
    )
    assert not out.exists()
    monkeypatch.setattr(C, "physical_memory", lambda: 2 * est)
    C.check_memory(cfg)  # fits: no error


def test_a_sweep_whose_runs_do_not_fit_in_memory_is_refused_before_running(monkeypatch, tmp_path):
    p = _toml(
        tmp_path,
        '[base]\nrun = { collisions = 1000 }\n[axes]\n"initial.rows" = [10, 400]\n',
        "sw.toml",
    )
    small = Config(run={"collisions": 1000}).memory_estimate()
    monkeypatch.setattr(C, "physical_memory", lambda: 2 * small)
    _refused(_invoke("sweep", p, "--out", tmp_path / "o"), "rows=400", "GB of memory")
    assert not (tmp_path / "o").exists()


def test_a_file_given_as_a_run_directory_is_called_a_file(tmp_path):
    f = _toml(tmp_path, "seed = 1\n")
    for cmd in ("info", "resume", "snapshot"):
        _refused(_invoke(cmd, f), "a file, not a run directory")


def test_the_memory_estimate_grows_with_the_disks_the_grid_and_the_strips():
    base = Config()
    assert Config(initial={"rows": 20}).memory_estimate() > base.memory_estimate()
    assert Config(system={"length": 100.0}).grid_cells() > 9 * base.grid_cells()
    fine = Config(measure={"strip_width": 0.01})
    assert fine.strips_estimate() > 20 * base.strips_estimate()
    assert fine.memory_estimate(measure=False) == base.memory_estimate(measure=False)


# --------------------------------------------------------------------------- pictures
@pytest.mark.parametrize(
    "args, option",
    [
        (("movie", "--fps", "0"), "--fps"),
        (("movie", "--fps", "-1"), "--fps"),
        (("movie", "--fps", "nan"), "--fps"),
        (("movie", "--dpi", "0"), "--dpi"),
        (("movie", "--stride", "0"), "--stride"),
        (("snapshot", "--dpi", "0"), "--dpi"),
        (("snapshot", "--dpi", "-5"), "--dpi"),
        (("plot", "--dpi", "0"), "--dpi"),
    ],
)
def test_picture_commands_refuse_a_non_positive_frame_rate_or_resolution(tmp_path, args, option):
    cmd, *rest = args
    msg = _refused(_invoke(cmd, tmp_path, *rest), option)
    assert "no such run directory" not in msg and "not found" not in msg


def test_the_picture_functions_refuse_a_non_positive_frame_rate_or_resolution(tmp_path):
    from granflow.plots.movie import MovieError, render_movie
    from granflow.plots.snapshot import SnapshotError, save_snapshot

    for kw in ({"fps": 0.0}, {"fps": -1.0}, {"dpi": 0}):
        with pytest.raises(MovieError, match=next(iter(kw))):
            render_movie(tmp_path / "t.gsd", tmp_path / "m.gif", **kw)
    with pytest.raises(SnapshotError, match="dpi"):
        save_snapshot(tmp_path, dpi=0)


# --------------------------------------------------------------------------- geometry fields
@pytest.mark.parametrize(
    "data, field",
    [
        ({"system": {"kind": "chute", "height": 5.0}}, "system.height"),
        ({"system": {"kind": "box", "angle": 20.0}}, "system.angle"),
        ({"system": {"kind": "couette", "height": 20.0, "angle": 10.0}}, "system.angle"),
        ({"system": {"kind": "shear", "shear_rate": 1.0, "angle": 45.0}}, "system.angle"),
        ({"system": {"kind": "box"}, "walls": {"bottom": {"restitution": 0.5}}}, "walls.bottom"),
        (
            {"system": {"kind": "shear", "shear_rate": 1.0}, "walls": {"bottom": {"closure": "B"}}},
            "walls.bottom",
        ),
        ({"system": {"kind": "box"}, "engine": {"grid_update": 0}}, "engine.grid_update"),
    ],
)
def test_a_geometry_field_the_kind_does_not_use_is_refused(data, field):
    with pytest.raises(ConfigError) as info:
        Config.model_validate({**data, "initial": {"rows": 2, "columns": 2}})
    msg = str(info.value)
    assert field in msg and "not used by kind" in msg and data["system"]["kind"] in msg


def test_system_height_on_a_chute_is_refused_on_the_command_line(tmp_path):
    cfg = _toml(tmp_path, '[system]\nkind = "chute"\nheight = 5.0\n')
    _refused(
        _invoke("run", cfg, "--out", tmp_path / "out", "-q"),
        "system.height = 5.0",
        "'chute'",
        "leave it out",
    )


@pytest.mark.parametrize(
    "data",
    [
        {},
        {"system": {"kind": "box", "height": 12.0}, "initial": {"rows": 2, "columns": 2}},
        {"system": {"kind": "shear", "solid_fraction": 0.3, "shear_rate": 1.0}},
        {"system": {"kind": "couette", "height": 30.0}, "walls": {"bottom": {"closure": "B"}}},
    ],
)
def test_every_geometry_reloads_its_own_resolved_config(data):
    cfg = Config.model_validate(data)
    assert Config.from_toml(cfg.to_toml()) == cfg


def _shipped_configs():
    """``(name, config)`` of every config granflow ships: examples/**/*.toml (a sweep: each
    of its points), the reproduce cases and their shear/Couette runs."""
    for p in sorted((REPO / "examples").rglob("*.toml")):
        name = str(p.relative_to(REPO))
        if "[axes]" in p.read_text():
            for pt in Sweep.from_toml(p).points():
                yield f"{name} {pt.label}", pt.config
        else:
            yield name, Config.load(p)
    from granflow.measure.rheology import couette_config, simple_shear_config
    from granflow.reproduce.campbell1985 import cases

    for c in cases.CASES:
        for s in c.seeds:
            yield f"reproduce {c.name}.s{s}", c.config(s)
            yield f"reproduce {c.name}.s{s} quick", c.config(s, scale=0.01)
    for _, kind, value, _, _ in cases.chi_tasks():
        yield (
            f"reproduce chi {kind} {value}",
            simple_shear_config(float(value)) if kind == "shear" else couette_config(str(value)),
        )


def test_every_shipped_example_config_is_valid():
    names = []
    for name, cfg in _shipped_configs():
        assert isinstance(cfg, Config), name
        C.check_memory(cfg)  # and fits on this machine
        names.append(name)
    assert len(names) > 100
    assert any("examples/shear/sweep.toml" in n for n in names)
    assert any("examples/sweeps/depth_wall.toml" in n for n in names)
    assert any(n.startswith("reproduce chi couette") for n in names)
    from granflow.reproduce.campbell1985 import cases

    assert len(cases.run_configs()) == sum(len(c.seeds) for c in cases.CASES)


# --------------------------------------------------------------------------- sweeps
def test_sweep_help_shows_the_base_and_axes_tables():
    r = _invoke("sweep", "--help")
    assert r.exit_code == 0, r.output
    assert "[base]" in r.output and "[axes]" in r.output


def test_no_help_text_loses_its_square_brackets():
    """Rich markup takes ``[word]`` for a style: every bracket of a help text shows."""
    import re

    import typer.main

    group = typer.main.get_command(app)
    for name, cmd in group.commands.items():
        texts = [p.help for p in cmd.params if getattr(p, "help", None)]
        shown = _invoke(name, "--help").output
        for t in texts:
            for word in re.findall(r"\[(\w+)\]", t.replace("\\[", "[")):
                assert f"[{word}]" in shown, (name, word, shown)


@pytest.mark.parametrize(
    "axes",
    [
        {"system.angle": {"start": 0, "stop": 45, "num": 100_000_000}},
        {"system.angle": {"start": 0.0, "stop": 45.0, "step": 1e-6}},
        {
            "system.angle": {"start": 20, "stop": 40, "num": 100},
            "collisions.restitution": {"start": 0.5, "stop": 0.9, "num": 100},
            "seed": {"start": 1, "stop": 100, "step": 1},
        },
    ],
)
def test_a_sweep_beyond_the_bound_is_refused_before_expanding(tmp_path, axes):
    t0 = time.perf_counter()
    with pytest.raises(SweepError) as info:
        Sweep(Config(run={"collisions": 1000}), axes)
    assert time.perf_counter() - t0 < 5
    msg = str(info.value)
    assert f"{MAX_POINTS:,d}" in msg and (
        "100,000,000" in msg or "45,000,001" in msg or "1,000,000 runs" in msg
    ), msg


def test_an_oversized_sweep_file_is_refused_on_the_command_line(tmp_path):
    p = _toml(
        tmp_path, '[axes]\n"system.angle" = { start = 0, stop = 45, num = 100000000 }\n', "sw.toml"
    )
    t0 = time.perf_counter()
    _refused(
        _invoke("sweep", p, "--out", tmp_path / "o", "--dry-run"), "100,000,000", f"{MAX_POINTS:,d}"
    )
    assert time.perf_counter() - t0 < 10


# --------------------------------------------------------------------------- jammed flows
def test_the_jam_message_suggests_a_period_that_is_not_a_whole_number_of_diameters():
    # 3x4 disks from rest at 20 deg on L = 10 R: the bottom row crystallizes and jams
    cfg = Config(
        system={"angle": 20.0},
        initial={"rows": 3, "columns": 4, "velocity": 0.0, "flow_velocity": 0.0, "spin": 0.0},
        engine={"jam_window": 1000},
    )
    sim = Simulation(cfg)
    with pytest.raises(SimulationError) as info:
        sim.run(collisions=5_000_000)
    msg = str(info.value)
    assert msg.startswith("the flow jammed")  # what the sweep's flow map looks for
    assert "system.length = 10.5" in msg and "whole number of diameters" in msg
    assert "system.angle = 20" in msg
    # the engine's knob is the last resort, not the advice
    assert msg.index("system.length = 10.5") < msg.index("jam_fraction")
    assert "set engine.jam_fraction = 1 to go on" not in msg


# --------------------------------------------------------------------------- the safety net
def _boom(*a, **k):
    raise RuntimeError("something nobody expected")


def test_an_unexpected_error_is_a_short_message_not_a_traceback(monkeypatch, capsys, tmp_path):
    import granflow.cli.files as F

    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    monkeypatch.setattr(F, "run_info", _boom)
    monkeypatch.setattr(sys, "argv", ["granflow", "info", str(tmp_path)])
    with pytest.raises(SystemExit) as info:
        cli.main()
    assert info.value.code == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "unexpected RuntimeError" in err and "something nobody expected" in err
    assert "test_inputs.py" in err and "(_boom)" in err  # where it happened
    assert "report" in err and "--debug" in err and cli.DEBUG_ENV in err
    assert len(err.strip().splitlines()) <= 2


def test_the_safety_net_names_the_run_error_file(monkeypatch, capsys, tmp_path):
    import granflow.cli.files as F

    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    (tmp_path / "error.txt").write_text("details\n")
    monkeypatch.setattr(F, "run_info", _boom)
    monkeypatch.setattr(cli, "current_run", [tmp_path])
    monkeypatch.setattr(sys, "argv", ["granflow", "info", str(tmp_path)])
    with pytest.raises(SystemExit):
        cli.main()
    assert str(tmp_path / "error.txt") in capsys.readouterr().err


@pytest.mark.parametrize("how", ["flag", "env"])
def test_debug_mode_shows_the_traceback(monkeypatch, tmp_path, how):
    import granflow.cli.files as F

    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    monkeypatch.setattr(F, "run_info", _boom)
    argv = ["granflow", "info", str(tmp_path)]
    if how == "flag":
        argv.insert(1, "--debug")
    else:
        monkeypatch.setenv(cli.DEBUG_ENV, "1")
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(RuntimeError, match="something nobody expected"):
        cli.main()
