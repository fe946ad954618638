"""Robot specs: loading, validation (one ConfigError naming the key), the robot's config layer,
and the scenarios a robot's modes refuse. No simulation runs here."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from robot_helpers import load_or_skip

from rollwalk.errors import ConfigError
from rollwalk.robot.catalog import figures
from rollwalk.robot.model import RobotModel
from rollwalk.robot.spec import DEFAULT_ROBOT, known_robots, load_spec
from rollwalk.scenarios import get_scenario
from rollwalk.scenarios.robot_layer import robot_layer

SHIPPED_SPEC = Path(load_spec(DEFAULT_ROBOT).source)


def test_known_robots() -> None:
    assert {"wheeled-biped", "upkie", "cookie"} <= set(known_robots())


def test_the_shipped_spec_builds_the_default_model() -> None:
    default, from_spec = RobotModel.default(), RobotModel.from_spec(DEFAULT_ROBOT)
    assert from_spec.urdf_path == default.urdf_path  # the shipped URDF is used as it is
    assert from_spec.actuated_joint_names == default.actuated_joint_names
    assert from_spec.wheel_frame_names == default.wheel_frame_names == default.wheel_body_names
    np.testing.assert_array_equal(from_spec.nominal_configuration(), default.nominal_configuration())
    assert robot_layer(load_spec(DEFAULT_ROBOT), default) == {}


@pytest.mark.parametrize("name", ["upkie", "cookie"])
def test_third_party_robot(name: str) -> None:
    robot = load_or_skip(name)
    assert robot.num_actuated == 6 and robot.nv == 12 and robot.nq == 15  # wheels as (cos, sin)
    assert all(j.nq == 2 for j in robot.joints if j.name.endswith("wheel"))
    assert np.all(np.isinf(robot.position_lower[list(robot.wheel_joint_indices)]))
    q = robot.nominal_configuration()
    # the added axle frames: at the tyre centres, local y along the wheel joint's axis (± world y)
    robot.wheel_centre_positions_world(q)
    for f in robot.wheel_frame_ids:
        assert abs(abs(robot.data.oMf[f].rotation[1, 1]) - 1.0) < 0.01
    np.testing.assert_allclose(robot.wheel_centre_positions_world(q)[:, 2].min(), robot.wheel_radius)
    com = robot.com_position_world(q)
    wheels = robot.wheel_centre_positions_world(q)
    assert abs(com[0] - wheels[:, 0].mean()) < 1e-6  # balanced over the axles


def test_layer_scales_with_the_robot() -> None:
    robot = load_or_skip("upkie")
    layer = robot_layer(load_spec("upkie"), robot)
    f = figures(robot)
    assert layer["planner.com_height"] == pytest.approx(f["com_height"])
    assert layer["terrain.max_height"] == pytest.approx(0.5 * 0.05)
    assert layer["wbc.hard_rank_tolerance"] == 1e-3  # its lateral rolling rows are nearly one
    # half of 2 × 1.7 N m / 0.05 m over 5.34 kg
    assert layer["planner.wheel_acceleration_max"] == pytest.approx(0.5 * 68.0 / 5.33922, rel=1e-3)
    assert layer["fall.min_base_height"] == pytest.approx(0.5 * f["base_height"])


def test_prepare_applies_the_layer_and_keeps_user_values() -> None:
    load_or_skip("upkie")
    scenario = get_scenario("rolling-terrain")
    config = scenario.defaults()
    config.robot = "upkie"
    config.planner = type(config.planner)(**{**config.planner.__dict__, "lqr_r": 20.0})
    config.fall.max_tilt_rad = 0.7
    prepared = scenario.prepare(config)
    assert prepared.terrain.max_height == pytest.approx(0.025)
    assert prepared.planner.com_height < 0.4 and prepared.planner.lqr_r == 20.0
    assert prepared.fall.max_tilt_rad == 0.7
    again = scenario.prepare(prepared)  # idempotent
    assert again.planner == prepared.planner and again.terrain == prepared.terrain
    back = prepared
    back.robot = DEFAULT_ROBOT  # a sweep's grid switching back: the shipped defaults return
    shipped = scenario.prepare(back)
    assert shipped.terrain.max_height == scenario.defaults().terrain.max_height
    assert shipped.planner.com_height == scenario.defaults().planner.com_height


@pytest.mark.parametrize("scenario", ["walking", "hybrid-obstacle", "hybrid-walk"])
def test_stepping_is_refused_without_a_lateral_joint(scenario: str) -> None:
    config = get_scenario(scenario).defaults()
    config.robot = "upkie"
    with pytest.raises(ConfigError, match="needs mode"):
        get_scenario(scenario).prepare(config)


def write_spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text)
    return path


GOOD = SHIPPED_SPEC.read_text().replace('"../assets/', f'"{SHIPPED_SPEC.parent.parent}/assets/')


@pytest.mark.parametrize(
    "edit, fragment",
    [
        (lambda s: s.replace("wheel_radius = 0.08", "wheel_radus = 0.08"), "unknown key"),
        (lambda s: s.replace("wheel_radius = 0.08", "wheel_radius = -1"), "wheel_radius must be"),
        (lambda s: s.replace('modes = ["roll", "step"]', 'modes = ["fly"]'), "modes must"),
        (lambda s: s.replace("left_knee = 0.9", "left_kne = 0.9"), "not a joint"),
        (lambda s: s.replace("wheeled_biped.urdf", "missing.urdf"), "URDF not found"),
        (lambda s: s.replace('"left_hip_roll",', '"left_hip_rol",', 1), "no joint named"),
        (lambda s: s.replace("[nominal]", "[nominal\n"), "malformed"),
        (lambda s: s.replace("[wheels]", '[wheels]\nprofile = "toroidal"'), "wheels.profile must be"),
        (lambda s: s.replace("[wheels]", '[wheels]\ncontact = "rim"'), "wheels.contact must be"),
        (lambda s: s.replace("[wheels]", '[wheels]\nprofile = "round"\ncontact = "patch"'), "a flat tyre's"),
    ],
)
def test_bad_specs_are_one_config_error(tmp_path: Path, edit, fragment: str) -> None:
    path = write_spec(tmp_path, edit(GOOD))
    with pytest.raises(ConfigError, match=fragment):
        RobotModel.from_spec(load_spec(path))


def test_a_spec_config_key_typo_is_a_config_error(tmp_path: Path) -> None:
    text = GOOD.replace('name = "wheeled-biped"', 'name = "copy"') + "\n[planner]\nlqr_rr = 1.0\n"
    scenario = get_scenario("stand")
    config = scenario.defaults()
    config.robot = str(write_spec(tmp_path, text))
    with pytest.raises(ConfigError, match="not a config key"):
        scenario.prepare(config)


def test_unknown_robot_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown robot 'nosuch'"):
        load_spec("nosuch")
    with pytest.raises(ConfigError, match="not found"):
        load_spec("/no/such/robot.toml")


def test_figures_are_finite() -> None:
    f = figures(RobotModel.default())
    assert f["mass"] == pytest.approx(26.1) and f["com_height"] == pytest.approx(0.542, abs=1e-3)
    assert all(math.isfinite(v) for v in f.values())


def test_torso_payload_is_where_the_spec_puts_it() -> None:
    """wheeled-biped-torso: the shipped URDF plus a 15 kg body 0.25 m above the pelvis. At any
    configuration its CoM is the mass-weighted mean of the shipped robot's and the payload's."""
    torso, shipped = RobotModel.from_spec("wheeled-biped-torso"), RobotModel.default()
    assert torso.total_mass == pytest.approx(shipped.total_mass + 15.0, rel=1e-12)
    q = torso.nominal_configuration()
    import pinocchio as pin

    pelvis = pin.XYZQUATToSE3(q[0:7])
    payload = pelvis.translation + pelvis.rotation @ np.array([0.0, 0.0, 0.25])
    expected = (shipped.total_mass * shipped.com_position_world(q) + 15.0 * payload) / torso.total_mass
    np.testing.assert_allclose(torso.com_position_world(q), expected, atol=1e-12)
    wheels = torso.wheel_centre_positions_world(q)
    assert abs(torso.com_position_world(q)[0] - wheels[:, 0].mean()) < 1e-6  # balanced


@pytest.mark.parametrize(
    "payload, fragment",
    [
        ('name = "t"\nparent = "nosuch"\nmass = 1.0\ncom = [0, 0, 0]\ninertia = [1, 1, 1]', "no link"),
        ('name = "t"\nparent = "pelvis"\nmass = -1.0\ncom = [0, 0, 0]\ninertia = [1, 1, 1]', "mass must"),
        ('name = "t"\nparent = "pelvis"\nmass = 1.0\ncom = [0, 0]\ninertia = [1, 1, 1]', "com must"),
        ('name = "t"\nparent = "pelvis"\nmas = 1.0\ncom = [0, 0, 0]\ninertia = [1, 1, 1]', "unknown"),
    ],
)
def test_bad_payloads_are_one_config_error(tmp_path: Path, payload: str, fragment: str) -> None:
    path = write_spec(tmp_path, GOOD + "\n[[payloads]]\n" + payload + "\n")
    with pytest.raises(ConfigError, match=fragment):
        RobotModel.from_spec(load_spec(path))


def test_a_round_tyre_is_a_sphere_of_the_cylinder_radius(tmp_path: Path) -> None:
    """``[wheels] profile = "round"``: the prepared URDF's tyre collision is a sphere of the
    cylinder's radius at the same origin; the flat default keeps the URDF as it is."""
    import xml.etree.ElementTree as ET

    path = write_spec(tmp_path, GOOD.replace("[wheels]", '[wheels]\nprofile = "round"'))
    spec = load_spec(path)
    assert spec.tyre_profile == "round" and load_spec(DEFAULT_ROBOT).tyre_profile == "flat"
    robot = RobotModel.from_spec(spec)
    shipped = ET.parse(RobotModel.default().urdf_path).getroot()
    root = ET.parse(robot.urdf_path).getroot()
    for name in robot.wheel_body_names:
        (before,) = [k for k in shipped.iter("link") if k.get("name") == name]
        (after,) = [k for k in root.iter("link") if k.get("name") == name]
        assert after.find("collision/geometry/cylinder") is None
        sphere = after.find("collision/geometry/sphere")
        assert sphere.get("radius") == before.find("collision/geometry/cylinder").get("radius")
        assert after.find("collision/origin").attrib == before.find("collision/origin").attrib
    np.testing.assert_array_equal(robot.nominal_configuration(), RobotModel.default().nominal_configuration())


def test_a_tyre_patch_is_a_sphere_with_the_pivot_arm_of_a_uniform_line(tmp_path: Path) -> None:
    """``[wheels] contact = "patch"``: the tread's centre (a sphere of the cylinder's radius) and
    the pivot moment bound of a uniformly loaded line of width w, ∫ μ (f/w)|s| ds = μ f w/4; the
    default (the URDF's cylinder) has no pivot arm."""
    import xml.etree.ElementTree as ET

    spec = load_spec(write_spec(tmp_path, GOOD.replace("[wheels]", '[wheels]\ncontact = "patch"')))
    assert spec.tyre_contact == "patch" and load_spec(DEFAULT_ROBOT).tyre_contact == "rims"
    robot = RobotModel.from_spec(spec)
    assert RobotModel.default().tyre_pivot_arm == 0.0
    # the line's moment from its discretisation: n equal loads f/n at uniform spacing over w
    n, mu, f, w = 2001, 0.8, 30.0, robot.wheel_width
    s = (np.arange(n) + 0.5) / n * w - 0.5 * w
    assert robot.tyre_pivot_arm * mu * f == pytest.approx(np.sum(mu * (f / n) * np.abs(s)), rel=1e-6)
    root = ET.parse(robot.urdf_path).getroot()
    for name in robot.wheel_body_names:
        (link,) = [k for k in root.iter("link") if k.get("name") == name]
        assert link.find("collision/geometry/cylinder") is None
        assert link.find("collision/geometry/sphere") is not None


def test_a_round_tyre_needs_a_collision_cylinder(tmp_path: Path) -> None:
    text = GOOD.replace("[wheels]", '[wheels]\nprofile = "round"').replace(
        '"left_wheel_link", "right_wheel_link"', '"pelvis", "right_wheel_link"'
    )
    with pytest.raises(ConfigError, match="one collision cylinder on link 'pelvis'"):
        RobotModel.from_spec(load_spec(write_spec(tmp_path, text)))
