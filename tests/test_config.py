"""Config validation: every bad input is a ConfigError naming the field and the value;
TOML round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granflow import Config, ConfigError


def error_of(data: dict) -> str:
    with pytest.raises(ConfigError) as info:
        Config.model_validate(data)
    return str(info.value)


# --------------------------------------------------------------------------- ranges
@pytest.mark.parametrize(
    "data, field, value",
    [
        # normal restitution e in [0, 1]
        ({"collisions": {"restitution": 1.5}}, "collisions.restitution", "1.5"),
        ({"collisions": {"restitution": -0.1}}, "collisions.restitution", "-0.1"),
        ({"collisions": {"restitution": math.nan}}, "collisions.restitution", "nan"),
        ({"walls": {"bottom": {"restitution": 1.01}}}, "walls.bottom.restitution", "1.01"),
        ({"walls": {"bottom": {"restitution": -1.0}}}, "walls.bottom.restitution", "-1.0"),
        # tangential restitution b in [-1, 1]
        (
            {"collisions": {"tangential_restitution": -1.5}},
            "collisions.tangential_restitution",
            "-1.5",
        ),
        (
            {"collisions": {"tangential_restitution": 1.000001}},
            "collisions.tangential_restitution",
            "1.000001",
        ),
        (
            {"walls": {"bottom": {"closure": "general", "tangential_restitution": 2.0}}},
            "walls.bottom.tangential_restitution",
            "2.0",
        ),
        # friction mu >= 0
        ({"collisions": {"friction": -0.1}}, "collisions.friction", "-0.1"),
        (
            {"walls": {"bottom": {"closure": "general", "friction": -2.0}}},
            "walls.bottom.friction",
            "-2.0",
        ),
        # inclination in (-90, 90)
        ({"system": {"angle": 90.0}}, "system.angle", "90.0"),
        ({"system": {"angle": -90.0}}, "system.angle", "-90.0"),
        ({"system": {"angle": 135.0}}, "system.angle", "135.0"),
        # radius and mass > 0
        ({"particles": {"radius": 0.0}}, "particles.radius", "0.0"),
        ({"particles": {"radius": -1.0}}, "particles.radius", "-1.0"),
        ({"particles": {"mass": 0.0}}, "particles.mass", "0.0"),
        ({"particles": {"mass": -2.0}}, "particles.mass", "-2.0"),
        ({"particles": {"inertia_factor": 0.0}}, "particles.inertia_factor", "0.0"),
        # the period must be longer than a diameter
        ({"system": {"length": 1.5}}, "system.length", "1.5"),
        ({"system": {"length": 2.0}}, "system.length", "2.0"),
        (
            {"system": {"length": 3.0}, "particles": {"radius": 2.0}, "initial": {"columns": 1}},
            "system.length",
            "3.0",
        ),
        (
            {
                "system": {"kind": "box", "length": 10.0, "height": 1.5},
                "initial": {"rows": 1, "columns": 1},
            },
            "system.height",
            "1.5",
        ),
        (
            {"system": {"kind": "couette", "height": 2.0}, "initial": {"rows": 1}},
            "system.height",
            "2.0",
        ),
        # engine numerics
        ({"engine": {"v_min": -1e-3}}, "engine.v_min", "-0.001"),
        ({"engine": {"tc": -1.0}}, "engine.tc", "-1.0"),
        ({"seed": -1}, "seed", "-1"),
        ({"initial": {"rows": 0}}, "initial.rows", "0"),
        ({"initial": {"perturbation": 1.5}}, "initial.perturbation", "1.5"),
    ],
)
def test_out_of_range_value_names_field_and_value(data, field, value):
    msg = error_of(data)
    assert field in msg
    assert value in msg


def test_errors_are_also_raised_by_the_constructor_and_updated():
    with pytest.raises(ConfigError, match=r"collisions\.restitution = 2"):
        Config(collisions={"restitution": 2})
    with pytest.raises(ConfigError, match=r"system\.angle = 95"):
        Config().updated(system={"angle": 95})


def test_every_bad_field_is_reported():
    msg = error_of(
        {
            "collisions": {"restitution": 2.0, "tangential_restitution": 3.0},
            "system": {"angle": 100.0},
        }
    )
    for field in ("collisions.restitution", "collisions.tangential_restitution", "system.angle"):
        assert field in msg


# --------------------------------------------------------------------------- lattice
@pytest.mark.parametrize(
    "data, words",
    [
        # spacing L / columns = 10/6 < 2R: the disks overlap
        ({"initial": {"columns": 6}}, ["initial", "10x6", "1.667"]),
        ({"initial": {"spacing": 1.5}}, ["initial", "1.5"]),
        (
            {
                "system": {"kind": "box", "length": 10.0, "height": 10.0},
                "initial": {"rows": 6, "columns": 4},
            },
            ["initial", "6x4"],
        ),
        # it does not fit: 4 columns at spacing 3 need 12 R > L = 10 R
        ({"initial": {"spacing": 3.0}}, ["initial.columns = 4", "12", "system.length = 10"]),
        (
            {
                "system": {"kind": "box", "length": 10.0, "height": 10.0},
                "initial": {"rows": 4, "columns": 2, "spacing": 3.0},
            },
            ["initial.rows = 4", "12"],
        ),
    ],
)
def test_bad_lattice_names_the_lattice(data, words):
    msg = error_of(data)
    for w in words:
        assert w in msg, (w, msg)


def test_lattice_with_room_to_spare_is_accepted():
    cfg = Config(initial={"columns": 4})  # the paper's 2.5 R
    assert cfg.lattice_spacing() == (2.5, 2.5)


@pytest.mark.parametrize("columns, length", [(5, 10.0), (20, 40.0)])
def test_rows_that_close_into_rings_of_touching_disks_are_refused(columns, length):
    msg = error_of({"system": {"length": length}, "initial": {"columns": columns}})
    for w in (
        "initial",
        f"{columns} columns",
        "2 R",
        f"system.length = {length:g} R",
        "ring of touching disks",
    ):
        assert w in msg, (w, msg)


def test_columns_that_close_into_rings_across_a_periodic_height_are_refused():
    # a fully periodic box 16 R on a side: 8 rows at 2 R close each column into a ring
    msg = error_of(
        {
            "system": {"kind": "box", "solid_fraction": math.pi / 16},
            "initial": {"rows": 8, "columns": 2},
        }
    )
    for w in ("initial", "8 rows", "each column", "the height = 16 R"):
        assert w in msg, (w, msg)
    # the same lattice on a chute (open top) is not periodic in y: no ring
    Config(system={"length": 16.0}, initial={"rows": 8, "columns": 2})


def test_a_ring_of_touching_disks_cannot_advance_in_time():
    """Why the lattice above is refused: five touching disks round a period of 10 R (each
    disk given a random velocity) collide at t = 0 without end. Built by hand, the state
    passes the overlap check, and the run stops with the engine's stall error."""
    from granflow import Simulation, SimulationError
    from granflow.state import State

    rng = np.random.default_rng(3)
    pos = np.column_stack([np.arange(5) * 2.0 + 1.0, np.full(5, 4.0)])
    st = State(
        pos,
        rng.uniform(-1, 1, (5, 2)),
        np.zeros(5),
        np.ones(5),
        np.ones(5),
        np.full(5, 0.5),
        (10.0, math.inf),
    )
    sim = Simulation(Config(), state=st)
    with pytest.raises(SimulationError, match="stopped advancing at t = 0"):
        sim.run(collisions=10**6)


# --------------------------------------------------------------------------- keys, types
@pytest.mark.parametrize(
    "data, field",
    [
        ({"sead": 1}, "sead"),
        ({"system": {"angel": 30.0}}, "system.angel"),
        ({"walls": {"bottom": {"closur": "A"}}}, "walls.bottom.closur"),
        ({"engine": {"vmin": 0.0}}, "engine.vmin"),
    ],
)
def test_unknown_keys_are_refused(data, field):
    msg = error_of(data)
    assert field in msg
    assert "unknown key" in msg


@pytest.mark.parametrize(
    "data, field, value",
    [
        ({"system": {"angle": "steep"}}, "system.angle", "'steep'"),
        ({"system": {"kind": "funnel"}}, "system.kind", "'funnel'"),
        ({"initial": {"rows": 2.5}}, "initial.rows", "2.5"),
        ({"engine": {"debug": "maybe"}}, "engine.debug", "'maybe'"),
        ({"collisions": {"restitution": [0.5]}}, "collisions.restitution", "[0.5]"),
        ({"system": 5}, "system", "5"),
        ({"walls": {"bottom": {"closure": "C"}}}, "walls.bottom.closure", "'C'"),
    ],
)
def test_wrong_types_name_field_and_value(data, field, value):
    msg = error_of(data)
    assert field in msg
    assert value in msg


def test_wall_friction_needs_the_general_closure():
    msg = error_of({"walls": {"bottom": {"closure": "A", "friction": 0.5}}})
    assert "walls.bottom" in msg and "general" in msg


@pytest.mark.parametrize(
    "data, field",
    [
        ({"system": {"length": math.inf}}, "system.length"),
        ({"particles": {"radius": math.inf}}, "particles.radius"),
        ({"walls": {"bottom": {"velocity": math.nan}}}, "walls.bottom.velocity"),
        ({"initial": {"velocity": math.inf}}, "initial.velocity"),
        ({"system": {"angle": math.nan}}, "system.angle"),
    ],
)
def test_non_finite_values_are_refused(data, field):
    # TOML has inf and nan literals; a non-finite length, radius or speed is never meant
    msg = error_of(data)
    assert field in msg


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="TOML"):
        Config.from_toml("seed = ")
    with pytest.raises(ConfigError, match="nothere.toml"):
        Config.load(tmp_path / "nothere.toml")
    p = tmp_path / "bad.toml"
    p.write_text("[collisions]\nrestitution = 1.5\n")
    with pytest.raises(ConfigError) as info:
        Config.load(p)
    assert "bad.toml" in str(info.value) and "collisions.restitution = 1.5" in str(info.value)


# --------------------------------------------------------------------------- round trips
ROUND_TRIP = {
    "default": {},
    "angle and depth": {"system": {"angle": 20.0}, "initial": {"rows": 13}},
    "type B": {"walls": {"bottom": {"closure": "B", "restitution": 0.7}}},
    "general wall, friction": {
        "walls": {
            "bottom": {
                "closure": "general",
                "tangential_restitution": -0.3,
                "friction": 0.4,
                "velocity": 1.5,
            }
        },
        "collisions": {"restitution": 0.9, "tangential_restitution": 0.5, "friction": 0.2},
    },
    "box": {"system": {"kind": "box", "solid_fraction": 0.4}, "initial": {"rows": 6, "columns": 6}},
    "couette": {
        "system": {"kind": "couette", "height": 20.0, "wall_speed": 4.0},
        "walls": {"top": {"closure": "B"}},
        "initial": {"rows": 5},
    },
    "engine": {
        "engine": {"v_min": 0.0, "tc": 1e-4, "debug": True, "cell_size": 3.0},
        "seed": 12345,
    },
    "time-limited run": {"run": {"collisions": None, "time": 50.0}},
    "no wall-clock checkpoints": {"output": {"checkpoint_interval": None, "checkpoint_time": 5.0}},
}


@pytest.mark.parametrize("case", list(ROUND_TRIP))
def test_toml_round_trip(case):
    cfg = Config.model_validate(ROUND_TRIP[case])
    text = cfg.to_toml()
    back = Config.from_toml(text)
    assert back == cfg, f"lost in the round trip:\n{text}"


def test_toml_round_trip_through_a_file(tmp_path):
    cfg = Config(system={"angle": 40.0}, initial={"rows": 5}, seed=7)
    p = tmp_path / "c.toml"
    p.write_text(cfg.to_toml())
    assert Config.load(p) == cfg


def test_updated_keeps_explicit_none():
    # a time-limited run (collisions = None) must stay time-limited when another field
    # is updated (the CLI applies --seed after --time)
    cfg = Config(run={"collisions": None, "time": 50.0})
    assert cfg.updated(seed=3).run.collisions is None


def test_updated_changes_only_what_it_is_given():
    cfg = Config(system={"angle": 20.0}, collisions={"restitution": 0.9})
    new = cfg.updated(system={"length": 12.0})
    assert new.system.length == 12.0
    assert new.system.angle == 20.0
    assert new.collisions.restitution == 0.9
    assert cfg.system.length == 10.0  # the original is unchanged
