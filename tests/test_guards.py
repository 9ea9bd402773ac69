"""Guards against runs that cannot make sense or never end (issue 15): what the config
refuses before any work starts, what the run's watchdog stops at run time, and how honest
debug mode's overlap check is for long, fast runs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from granflow import Config, Simulation, SimulationError
from granflow.engine import core
from granflow.engine import loop as L
from granflow.state import State


def error_of(data: dict) -> str:
    with pytest.raises(ValueError) as info:
        Config.model_validate(data)
    return str(info.value)


# --------------------------------------------------------------------------- refused
@pytest.mark.parametrize(
    "data, kind",
    [
        ({"engine": {"v_min": 0.0}}, "chute"),
        (
            {
                "system": {"kind": "couette", "height": 20.0, "gravity": 0.5},
                "initial": {"rows": 5},
                "engine": {"v_min": 0.0},
            },
            "couette",
        ),
    ],
)
def test_a_velocity_floor_of_zero_is_refused_where_gravity_holds_disks_on_a_wall(data, kind):
    msg = error_of(data)
    for w in ("engine.v_min = 0.0", kind, "inelastic collapse", "allowed: > 0"):
        assert w in msg, (w, msg)


def test_a_velocity_floor_of_zero_stays_allowed_without_gravity_or_walls():
    # the elastic tests and the cooling validation turn the guard off on purpose
    Config(
        system={"kind": "box", "solid_fraction": 0.3},
        initial={"rows": 6, "columns": 6},
        engine={"v_min": 0.0},
    )
    Config(
        system={"kind": "couette", "height": 20.0, "wall_speed": 4.0},
        initial={"rows": 5},
        engine={"v_min": 0.0},
    )
    # the TC model guards instead of the floor (elastic collisions at short intervals)
    Config(engine={"v_min": 0.0, "tc": 1e-4})
    # an elastic chute cannot collapse either
    Config(
        collisions={"restitution": 1.0},
        walls={"bottom": {"restitution": 1.0}},
        engine={"v_min": 0.0},
    )


@pytest.mark.parametrize("v_min", [100.0, 0.2])
def test_a_velocity_floor_that_would_rule_the_flow_is_refused(v_min):
    msg = error_of({"engine": {"v_min": v_min}})
    for w in (
        f"engine.v_min = {v_min:g}",
        "velocity scale is only 1 sqrt(gR) (sqrt(g R))",
        "allowed: 0 < v_min <= 0.1",
    ):
        assert w in msg, (w, msg)


def test_the_velocity_floors_bound_follows_the_configs_velocity_scale():
    cfg = Config(engine={"v_min": 0.1})  # a tenth of sqrt(gR): the largest allowed
    assert cfg.velocity_scale() == 1.0
    # a couette driven at U = 40: its scale is the wall speed
    couette = {
        "system": {"kind": "couette", "height": 20.0, "wall_speed": 40.0},
        "initial": {"rows": 5},
    }
    assert Config(**couette, engine={"v_min": 4.0}).velocity_scale() == 40.0
    assert "<= 0.1 x that = 4" in error_of({**couette, "engine": {"v_min": 4.5}})
    # a chute's flow is set by gravity, not by how fast it is started
    assert Config(initial={"velocity": 50.0}).velocity_scale() == 1.0


@pytest.mark.parametrize("gravity", [0.0])
def test_a_chute_without_gravity_is_refused(gravity):
    msg = error_of({"system": {"gravity": gravity}})
    for w in ("system.gravity = 0.0", "driven by gravity alone", "never ends", "allowed: > 0"):
        assert w in msg, (w, msg)
    # other geometries need none
    Config(
        system={"kind": "couette", "height": 20.0, "wall_speed": 4.0, "gravity": 0.0},
        initial={"rows": 5},
    )


def test_a_max_velocity_the_config_itself_reaches_is_refused():
    # the base case starts at u = 5 +- 3 (a chute's scale sqrt(gR) is only 1)
    msg = error_of({"run": {"max_velocity": 10.0}})
    for w in ("run.max_velocity = 10", "at the start", "at once", "more than 11", '"none"'):
        assert w in msg, (w, msg)
    msg = error_of(
        {"run": {"max_velocity": 0.5}, "initial": {"velocity": 0.0, "flow_velocity": 0.0}}
    )
    assert "(sqrt(g R)), its velocity scale" in msg and "more than 1" in msg
    Config(run={"max_velocity": 12.0})
    assert Config(run={"max_velocity": None}).run.max_velocity is None
    assert Config().run.max_velocity == 1000.0


# --------------------------------------------------------------------------- stopped
def _chattering_disk() -> Simulation:
    """One disk dropped on a 30 deg chute with a velocity floor far below round-off
    (1e-300, as good as none): after ~46 sqrt(R/g) it chatters on the floor at
    v ~ 1e-14, 10^-15 sqrt(R/g) per event. ``run(time=10)`` from there never returned."""
    return Simulation(Config(initial={"rows": 1, "columns": 1}, engine={"v_min": 1e-300}))


def test_a_disk_chattering_on_the_floor_stops_the_run_instead_of_hanging():
    sim = _chattering_disk()
    # the collision cap keeps the old code from hanging the suite: it returns at ~t = 46
    with pytest.raises(SimulationError) as info:
        sim.run(time=100.0, collisions=5_000_000)
    msg = str(info.value)
    for w in (
        "simulated time stopped advancing",
        "per event per disk",
        "engine.v_min = 1e-300",
        "raise engine.v_min",
    ):
        assert w in msg, (w, msg)
    assert info.value.verdict == "stalled"
    assert sim.collisions < 3_000_000  # found within a couple of watch windows
    assert 40.0 < sim.state.time < 50.0


def test_a_stall_is_measured_against_the_event_rate_seen_earlier(monkeypatch):
    # without the absolute floor the watchdog still finds it: the time per event fell by
    # more than STALL_FRACTION from what the falling, sliding disk had
    import granflow.simulation as S

    monkeypatch.setattr(S, "STALL_TIME_SCALE", 0.0)
    sim = _chattering_disk()
    with pytest.raises(SimulationError, match="an earlier window had"):
        sim.run(time=100.0, collisions=5_000_000)


def test_a_flowing_chute_is_left_alone_by_the_watchdog():
    sim = Simulation(Config())
    sim.run(collisions=300_000)  # three stall windows and tens of runaway checks
    assert sim.collisions == 300_000


def test_where_the_watchdog_looks_changes_no_trajectory(monkeypatch):
    """The runaway checks cut the compiled loop's chunks in time; where a chunk ends must
    not change a bit of the run."""
    import granflow.simulation as S

    a = Simulation(Config())
    a.run(collisions=50_000)
    monkeypatch.setattr(S, "WATCH_TIME", 0.01)  # a look every 0.01 sqrt(R/g): ~4000 cuts
    b = Simulation(Config())
    b.run(collisions=50_000)
    assert a.state.time == b.state.time
    np.testing.assert_array_equal(a.state.positions, b.state.positions)
    np.testing.assert_array_equal(a.state.velocities, b.state.velocities)
    np.testing.assert_array_equal(a.state.spin, b.state.spin)


def _accelerating() -> Config:
    # 45 deg, eps_p = 0.9: the bed turns into a gas that accelerates without bound
    return Config(
        system={"angle": 45.0},
        collisions={"restitution": 0.9},
        run={"max_velocity": 30.0, "collisions": 3_000_000},
    )


def test_an_accelerating_chute_stops_as_accelerating_stopped():
    from granflow.simulation import RunawayFlow

    sim = Simulation(_accelerating())
    with pytest.raises(RunawayFlow) as info:
        sim.run(collisions=3_000_000)
    msg = str(info.value)
    for w in ("accelerating, stopped", "run.max_velocity = 30", "lower system.angle"):
        assert w in msg, (w, msg)
    assert info.value.verdict == "accelerating, stopped"
    # looked at every 10 sqrt(R/g) at least: stopped soon after passing the limit
    st = sim.state
    _, vel = L.synchronized(st.time, st.pos, st.vel, st.tref, st.gravity)
    rms = math.sqrt(float(np.mean(np.sum(vel**2, axis=1))))
    assert 30.0 < rms < 30.0 + 10.0 * math.sin(math.radians(45.0)) + 5.0


def test_a_stopped_run_shows_its_verdict_in_the_run_directory(tmp_path):
    from granflow.cli.files import run_info
    from granflow.runner import execute

    with pytest.raises(SimulationError):
        execute(_accelerating(), tmp_path, handle_signals=False)  # measured, as `granflow run`
    status = json.loads((tmp_path / "status.json").read_text())
    assert status["state"] == "failed"
    assert status["verdict"] == "accelerating, stopped"
    assert "RunawayFlow: accelerating, stopped" in status["error"]
    assert "run.max_velocity" in status["hint"] or "change what the error says" in status["hint"]
    text = (tmp_path / "error.txt").read_text()
    first, _, rest = text.partition("\n")
    assert "accelerating, stopped" in first
    assert "verdict    accelerating, stopped" in rest
    # an outcome of the flow, not a bug: no traceback; the last line is the error (what a
    # sweep reports, and what its flow map reads)
    assert "Traceback" not in text
    assert text.strip().splitlines()[-1].startswith("RunawayFlow: accelerating, stopped")
    assert run_info(tmp_path)["steady_state"] == "accelerating, stopped"


def test_a_bed_dilated_into_a_gas_stops_as_a_runaway_gas():
    from granflow.simulation import RunawayFlow

    cfg = Config(initial={"rows": 1, "columns": 4})
    n = 4
    pos = np.column_stack([np.arange(n) * 2.5 + 1.2, np.full(n, 2e4)])  # 10^4 depths up
    vel = np.column_stack([np.full(n, 3.0), np.zeros(n)])
    st = State(pos, vel, np.zeros(n), np.ones(n), np.ones(n), np.full(n, 0.5), cfg.box_size)
    sim = Simulation(cfg, state=st)
    with pytest.raises(RunawayFlow) as info:
        sim.run(time=50.0)
    msg = str(info.value)
    for w in ("runaway gas, stopped", "mean height above the floor", "times the bed's depth"):
        assert w in msg, (w, msg)
    assert info.value.verdict == "runaway gas, stopped"
    assert sim.state.time <= 10.0 + 1e-9  # at the first look, 10 R/V in


# --------------------------------------------------------------------------- debug mode
def _fast_far_pair(overlap: float = 0.0) -> Simulation:
    """Two smooth elastic disks at y = 10^4 R, t = 3 x 10^5, colliding head-on again and
    again across the period at a closing speed of 1800 sqrt(gR): the state of a fast
    dilute flow late in a long run, built directly. The contact time is known to
    ulp(3 x 10^5) ~ 6e-11, so a contact lands up to ~5e-8 R off: over 1e-9 R."""
    cfg = Config(
        system={"angle": 0.0},
        initial={"rows": 1, "columns": 2},
        collisions={"restitution": 1.0, "tangential_restitution": -1.0},
        engine={"debug": True},
    )
    t0 = 3e5
    pos = np.array([[2.0, 1e4], [6.0, 1e4]])
    vel = np.array([[900.0, 0.0], [-900.0, 0.0]])
    st = State(
        pos,
        vel,
        np.zeros(2),
        np.ones(2),
        np.ones(2),
        np.full(2, 0.5),
        cfg.box_size,
        clock=np.array([t0]),
    )
    sim = Simulation(cfg, state=st)
    if overlap:
        sim.state.pos[1, 0] = sim.state.pos[0, 0] + 2.0 - overlap  # pushed into disk 0
        core.initialize(sim.state, sim.engine)
    return sim


def test_the_overlap_allowance_grows_with_coordinates_speeds_and_time():
    sim = _fast_far_pair()
    x = float(np.max(np.abs(sim.state.positions)))
    v = float(np.max(np.hypot(*sim.state.velocities.T)))
    expected = 1e-9 + L.ROUNDOFF_ULPS * 2.0**-52 * (x + v * sim.state.time)
    assert sim.overlap_allowed() == pytest.approx(expected, rel=1e-12)
    assert 1e-7 < sim.overlap_allowed() - 1e-9 < 1e-6
    # at the lattice start of the base case it is round-off of round-off
    base = Simulation(Config())
    assert base.overlap_allowed() - 1e-9 < 1e-12


def test_debug_mode_allows_the_round_off_of_a_fast_flow_far_from_the_origin():
    sim = _fast_far_pair()
    sim.run(collisions=2000)  # stopped with "overlap invariant violated" at 1e-9 R
    worst = float(sim.engine.diag[L.D_MAX_OVERLAP])
    assert worst > 1e-9  # the old absolute tolerance would have tripped
    assert worst <= sim.overlap_allowed()
    assert sim.engine.counters[L.C_OVERLAP] == 0


def test_debug_mode_still_stops_a_real_overlap_far_from_the_origin():
    sim = _fast_far_pair(overlap=1e-4)  # 100x the allowance at these scales
    with pytest.raises(SimulationError, match="overlap invariant violated") as info:
        sim.run(collisions=2000)
    assert "of round-off at the run's scales" in str(info.value)


def test_a_sweep_run_the_watchdog_stopped_as_runaway_maps_as_accelerating():
    import xarray as xr

    from granflow.plots.flowmap import NO_DATA, run_verdicts

    status = xr.DataArray(
        np.array(["failed"] * 4), dims=["angle"], coords={"angle": [40.0, 45.0, 50.0, 55.0]}
    )
    errors = np.array(
        [
            "granflow.simulation.RunawayFlow: accelerating, stopped at t = 80 (10,536 "
            "collisions): the disks' root-mean-square speed is 32.6 sqrt(gR)",
            "granflow.simulation.RunawayFlow: runaway gas, stopped at t = 13210",
            "granflow.simulation.SimulationError: the flow jammed at t = 34.2",
            "ValueError: something else",
        ]
    )
    ds = xr.Dataset({"status": status, "error": (("angle",), errors)})
    verdicts = run_verdicts(ds, xr.full_like(status, np.nan, dtype=float))
    assert list(verdicts.values) == ["accelerating", "accelerating", "arrested", NO_DATA]


def test_a_verdict_survives_the_trip_to_another_process():
    import pickle

    from granflow.simulation import RunawayFlow

    err = pickle.loads(
        pickle.dumps(
            RunawayFlow("accelerating, stopped at t = 80", verdict="accelerating, stopped")
        )
    )
    assert type(err) is RunawayFlow and err.verdict == "accelerating, stopped"
    assert str(err) == "accelerating, stopped at t = 80"


def test_a_resumed_run_has_the_watchdog_of_the_uninterrupted_one(tmp_path):
    from granflow.io.checkpoint import read_checkpoint, save_checkpoint

    a = Simulation(Config())
    a.run(collisions=250_000)  # two stall windows and many runaway looks
    assert a._watch_mark is not None and a._tau_ref > 0
    save_checkpoint(tmp_path / "c.h5", a)
    b = read_checkpoint(tmp_path / "c.h5").simulation()
    for k in ("_watch_mark", "_tau_ref", "_runaway_t"):
        assert getattr(b, k) == getattr(a, k), k
    a.run(collisions=100_000)
    b.run(collisions=100_000)
    np.testing.assert_array_equal(a.state.positions, b.state.positions)
    assert (a._watch_mark, a._tau_ref, a._runaway_t) == (b._watch_mark, b._tau_ref, b._runaway_t)
    # the limit changes only whether a run stops early: a checkpoint written before
    # run.max_velocity existed (or with another value) still belongs to its run
    assert Config().trajectory_hash() == Config(run={"max_velocity": None}).trajectory_hash()


def test_the_watchdog_does_not_stop_a_cooling_gas_every_few_collisions(monkeypatch):
    """A cooling inelastic gas's clock races ahead (Haff: its free time grows without
    bound): looks at fixed steps of simulated time made 20,000 collisions of 144 disks take
    575 s. The time-based looks thin out geometrically; the loop pauses a few dozen times."""
    from granflow.engine import core
    from tests.conftest import box_config

    calls = []
    advance = core.advance

    def counted(*a, **k):
        calls.append(1)
        if len(calls) > 1000:
            raise AssertionError("the run paused over 1000 times")
        return advance(*a, **k)

    monkeypatch.setattr(core, "advance", counted)
    sim = Simulation(box_config(n_side=12, nu=0.5, e=0.9, b=0.3))
    sim.run(collisions=20_000)
    assert sim.collisions == 20_000 and sim.state.time > 1e4
    assert len(calls) < 200
