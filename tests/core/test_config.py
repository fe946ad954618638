"""Layered configuration: TOML then --set overrides, parsed by declared type, clear errors."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from rollwalk.config import apply_overrides, field_paths, load_toml, set_value, to_dict
from rollwalk.errors import ConfigError


@dataclass
class Inner:
    gain: float = 1.0
    steps: int = 3
    side: Literal["left", "right"] = "left"
    enabled: bool = False
    weights: tuple[float, float] = (1.0, 2.0)


@dataclass
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    maybe: float | None = None


def test_every_field_is_reachable_by_dotted_key():
    assert set(field_paths(Outer())) == {
        "name",
        "inner.gain",
        "inner.steps",
        "inner.side",
        "inner.enabled",
        "inner.weights",
        "maybe",
    }


def test_overrides_are_parsed_by_type():
    cfg = Outer()
    apply_overrides(
        cfg,
        [
            "inner.gain=2.5",
            "inner.steps=7",
            "inner.side=right",
            "inner.enabled=true",
            "inner.weights=3,4",
            "maybe=0.5",
            "name=y",
        ],
    )
    assert cfg.inner.gain == 2.5 and isinstance(cfg.inner.gain, float)
    assert cfg.inner.steps == 7 and cfg.inner.side == "right" and cfg.inner.enabled is True
    assert cfg.inner.weights == (3.0, 4.0) and cfg.maybe == 0.5 and cfg.name == "y"
    set_value(cfg, "maybe", "none")
    assert cfg.maybe is None


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("inner.gian=1", "no 'gian'"),
        ("inner.gain=abc", "expected a number"),
        ("inner.gain=nan", "finite"),
        ("inner.steps=1.5", "integer"),
        ("inner.side=up", "choose one of left, right"),
        ("inner.enabled=maybe", "true or false"),
        ("inner=3", "is a section"),
        ("novalue", "key=value"),
        ("inner.weights=1,2,3", "expected 2 values"),
    ],
)
def test_bad_overrides_raise_clear_errors(override, fragment):
    with pytest.raises(ConfigError, match=fragment):
        apply_overrides(Outer(), [override])


def test_toml_layer(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('name = "from-file"\n[inner]\ngain = 4.0\nside = "right"\n')
    cfg = Outer()
    load_toml(cfg, path)
    apply_overrides(cfg, ["inner.gain=5"])  # --set wins over the file
    assert cfg.name == "from-file" and cfg.inner.side == "right" and cfg.inner.gain == 5.0
    assert to_dict(cfg)["inner"]["weights"] == [1.0, 2.0]


def test_toml_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_toml(Outer(), tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = = 3")
    with pytest.raises(ConfigError, match="malformed TOML"):
        load_toml(Outer(), bad)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[inner]\nfoo = 1\n")
    with pytest.raises(ConfigError, match="no 'foo'"):
        load_toml(Outer(), unknown)


@dataclass
class WithMap:
    weights: dict[str, float] = field(default_factory=lambda: {"com": 1.0, "posture": 0.05})


@pytest.mark.parametrize("value", ["", "3", "com"])
def test_a_map_set_as_a_whole_is_a_config_error(value):
    cfg = WithMap()
    with pytest.raises(ConfigError, match=r"weights=.*a map of named entries; set one, e.g. weights.com=1"):
        set_value(cfg, "weights", value)
    assert cfg.weights == {"com": 1.0, "posture": 0.05}


def test_a_map_set_as_a_whole_in_toml_names_the_section(tmp_path):
    path = tmp_path / "c.toml"
    from rollwalk.scenarios import get_scenario

    config = get_scenario("rolling").defaults()
    path.write_text("[wbc]\nweights = 3\n")
    with pytest.raises(ConfigError, match=r"wbc\.weights=3: a map of named entries"):
        load_toml(config, path)


@pytest.mark.parametrize(
    "q, solvable",
    [
        ((1.0, 1e4, 1.0, 1e3), True),  # the default
        ((0.0, 1.0, 1.0, 0.0), True),  # CoM velocity and cart position: enough
        ((1.0, 0.0, 0.0, 0.0), True),  # the CoM position alone sees both modes
        ((0.0, 1e4, 0.0, 1e3), False),  # no position weight: the common drift is unseen
        ((0.0, 0.0, 1.0, 1.0), True),  # no CoM weight: the falling mode is still stabilized
        ((0.0, 1.0, 0.0, 1.0), False),
        ((0.0, 0.0, 0.0, 0.0), False),
    ],
)
def test_lqr_weights_are_refused_exactly_when_the_riccati_equation_has_no_solution(q, solvable):
    import numpy as np
    import scipy.linalg

    from rollwalk.models.cart_lipm import CartLIPM
    from rollwalk.planning.config import PlannerConfig

    model = CartLIPM(0.54)
    try:
        model.lqr_gain(np.diag(q), 10.0)
        solved = True
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError, ValueError):
        solved = False
    assert solved == solvable  # the physics (SciPy) and the check agree
    if solvable:
        PlannerConfig(lqr_q=q)
    else:
        with pytest.raises(ConfigError, match=r"planner\.lqr_q"):
            PlannerConfig(lqr_q=q)


def _prepared(scenario: str, *overrides: str):
    from rollwalk.scenarios import get_scenario

    s = get_scenario(scenario)
    config = s.defaults()
    apply_overrides(config, overrides)
    return s.prepare(config)


@pytest.mark.parametrize(
    "scenario, override, key",
    [
        ("walking", "planner.step_duration=0.001", "planner.step_duration"),
        ("walking", "planner.step_duration=0.099", "planner.step_duration"),
        ("walking", "wbc.cop_fraction=2", "wbc.cop_fraction"),
        ("walking", "wbc.cop_fraction=-0.1", "wbc.cop_fraction"),
        ("walking", "wbc.torsion_coefficient=-1", "wbc.torsion_coefficient"),
        ("rolling", "wbc.weights.com=1e308", "wbc.weights.com"),
        ("walking", "wbc.single_support_weights.swing_wheel=-1", "wbc.single_support_weights.swing_wheel"),
        ("rolling", "wbc.levels.com=1000000", "wbc.levels.com"),
        ("rolling", "wbc.com_kp=-1,-1,-1", "wbc.com_kp"),  # this one ran, and passed
        ("walking", "wbc.swing_wheel_kd=-1", "wbc.swing_wheel_kd"),
        ("rolling", "planner.footstep_weight_velocity=1e308", "planner.footstep_weight_velocity"),
        ("rolling", "planner.footstep_weight_step=1e7", "planner.footstep_weight_step"),
        ("rolling", "planner.lqr_r=1e308", "planner.lqr_r"),
        ("rolling-terrain", "terrain.size_x=1e6", "terrain.size_x/size_y/resolution"),
        ("rolling-terrain", "terrain.resolution=1e-4", "terrain.size_x/size_y/resolution"),
        ("rolling-terrain", "terrain.resolution=0", "terrain.resolution"),
        ("rolling-terrain", "terrain.max_height=0", "terrain.max_height"),
        ("hybrid-obstacle", "hybrid.swing_rise_fraction=0", "hybrid.swing_rise_fraction"),
        ("hybrid-obstacle", "hybrid.swing_rise_fraction=0.6", "hybrid.swing_rise_fraction"),
        ("hybrid-obstacle", "hybrid.weight_shift_duration=0", "hybrid.weight_shift_duration"),
        ("hybrid-obstacle", "hybrid.max_swing_duration=-1", "hybrid.max_swing_duration"),
        ("hybrid-obstacle", "hybrid.schedule_lookahead_s=-1", "hybrid.schedule_lookahead_s"),
        ("hybrid-obstacle", "hybrid.apex_extra=-0.01", "hybrid.apex_extra"),
        ("hybrid-trench", "hybrid.gap_clearance=-0.01", "hybrid.gap_clearance"),
        ("hybrid-barrier", "hybrid.wall_margin=-0.01", "hybrid.wall_margin"),
        ("hybrid-obstacle", "obstacle.distance=-5", "obstacle.distance"),  # was a math domain error
        ("hybrid-trench", "trench.distance=-3", "trench.distance"),
        ("hybrid-barrier", "barrier.distance=-3", "barrier.distance"),
        ("rolling", "wbc.external_wrench_observer=yes", "wbc.external_wrench_observer"),
        ("rolling", "wbc.external_force_deadband=-1", "wbc.external_force_deadband"),
        ("rolling", "wbc.external_wrench_gain=0", "wbc.external_wrench_gain"),
        ("rolling", "wbc.external_wrench_gain=1001", "wbc.external_wrench_gain"),
    ],
)
def test_out_of_range_values_name_their_key(scenario, override, key):
    with pytest.raises(ConfigError) as info:
        _prepared(scenario, override)
    message = str(info.value)
    assert key in message and "\n" not in message


@pytest.mark.parametrize(
    "scenario, override",
    [
        ("walking", "planner.step_duration=0.1"),  # the shortest step accepted
        ("walking", "wbc.cop_fraction=1"),
        ("walking", "wbc.cop_fraction=0"),  # a centre of pressure on the centre line: a point contact
        ("rolling", "wbc.weights.com=1e6"),
        ("rolling", "wbc.weights.com=0"),
        ("rolling", "terrain.size_x=1e6"),  # flat ground has no heightfield to bound
        ("rolling-terrain", "terrain.size_x=300"),  # 6001 × 121 cells
        ("hybrid-obstacle", "hybrid.swing_rise_fraction=0.5"),
        ("hybrid-obstacle", "hybrid.lift_clearance=0"),
    ],
)
def test_the_edges_of_the_ranges_are_accepted(scenario, override):
    _prepared(scenario, override)


@pytest.mark.parametrize(
    "scenario, override, accepted",
    [
        ("hybrid-obstacle", "obstacle.inner_edge_y=3", False),  # ran and passed, stepping over air
        ("hybrid-obstacle", "obstacle.inner_edge_y=0.14", False),  # just beside the tyre
        ("hybrid-obstacle", "obstacle.inner_edge_y=0.12", True),  # under part of the tyre
        ("hybrid-trench", "trench.inner_edge_y=0.5", False),
        ("hybrid-trench", "trench.inner_edge_y=0.1", True),
    ],
)
def test_a_hybrid_obstacle_off_the_wheels_path_is_refused(scenario, override, accepted):
    from rollwalk.scenarios import get_scenario

    config = _prepared(scenario, override)
    if accepted:
        get_scenario(scenario).check(config)
    else:
        with pytest.raises(ConfigError, match="off the left wheel's track"):
            get_scenario(scenario).check(config)


@pytest.mark.parametrize(
    "scenario, override, accepted",
    [
        ("rolling", "command.speed=0", False),
        ("rolling", "command.speed=-1", True),  # backwards is rolling too
        ("rolling", "command.speed=0.05", True),
        ("rolling-terrain", "command.speed=0.0", False),
        ("hybrid-barrier", "barrier.overlap=-1", False),
        ("hybrid-barrier", "barrier.overlap=0", True),
        ("stand", "duration_s=0.5", False),
        ("stand", "duration_s=1.0", True),
    ],
)
def test_runs_that_would_pass_without_doing_anything_are_refused(scenario, override, accepted):
    from rollwalk.scenarios import get_scenario

    config = _prepared(scenario, override)
    if accepted:
        get_scenario(scenario).check(config)
    else:
        with pytest.raises(ConfigError):
            get_scenario(scenario).check(config)


def test_the_momentum_observer_gain_is_bounded_by_the_control_rate():
    """K_O Δt > 1 puts the discrete observer's pole 1 − K_O Δt below 0 (it rings); 1 is accepted."""
    with pytest.raises(ConfigError, match="wbc.external_wrench_gain"):
        _prepared("rolling", "wbc.external_wrench_gain=600", "timing.control_dt=0.002")
    _prepared("rolling", "wbc.external_wrench_gain=500", "timing.control_dt=0.002")
