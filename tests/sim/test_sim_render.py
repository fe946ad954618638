"""Offscreen rendering: a frame has the requested shape and shows something."""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.errors import DependencyError
from rollwalk.robot.model import RobotModel
from rollwalk.sim import make_backend
from rollwalk.sim.terrain import Terrain


def assert_not_blank(image: np.ndarray, height: int, width: int) -> None:
    assert image.shape == (height, width, 3) and image.dtype == np.uint8
    assert image.std() > 10.0, "the frame is (almost) uniform"
    # the robot is in the middle of the frame: the centre differs from the corners
    centre = image[height // 3 : 2 * height // 3, width // 3 : 2 * width // 3].reshape(-1, 3).mean(axis=0)
    corner = image[: height // 8, : width // 8].reshape(-1, 3).mean(axis=0)
    assert np.abs(centre - corner).max() > 5.0


def test_mujoco_frame_is_not_blank() -> None:
    sim = make_backend("mujoco", RobotModel.default(), Terrain.with_obstacle_box(1.0, 0.2))
    try:
        image = sim.render(160, 120)
    except DependencyError as exc:
        pytest.skip(f"no OpenGL context for MuJoCo offscreen rendering: {exc}")
    assert_not_blank(image, 120, 160)
    sim.step(10)
    assert sim.render(160, 120).shape == (120, 160, 3)  # renderer reused
    sim.close()


def test_pybullet_frame_is_not_blank() -> None:
    sim = make_backend("pybullet", RobotModel.default(), Terrain.flat())
    assert_not_blank(sim.render(160, 120), 120, 160)
    sim.close()


def test_camera_views_share_one_geometry_in_both_simulators() -> None:
    """Each video.view puts the camera where CameraView.eye_world says, in MuJoCo (its scene's
    camera after a render) and in PyBullet (the inverse of its view matrix); "front" is ahead
    of the robot (+x) looking back along −x, "side" on its right (−y)."""
    from rollwalk.sim.backend import CAMERA_VIEWS

    pelvis = np.zeros(3)
    front = CAMERA_VIEWS["front"].eye_world(pelvis)
    assert front[0] > 2.0 and abs(front[1]) < 1e-9 and front[2] > 0.0
    beside = CAMERA_VIEWS["front"].eye_world(np.array([1.0, 0.5, 0.9]))  # stays on the x axis
    assert abs(beside[1]) < 1e-9 and beside[0] > 3.0
    rear = CAMERA_VIEWS["rear"].eye_world(np.array([1.0, 0.5, 0.9]))
    assert rear[0] < -1.5 and abs(rear[1]) < 1e-9
    side = CAMERA_VIEWS["side"].eye_world(pelvis)
    assert side[1] < -2.0 and abs(side[0]) < 1e-9

    sim = make_backend("pybullet", RobotModel.default(), Terrain.flat())
    try:
        pelvis = np.asarray(sim._base_state()[0], float)
        for name, pose in CAMERA_VIEWS.items():
            world_from_camera = np.linalg.inv(np.reshape(sim.view_matrix(name), (4, 4)).T)
            np.testing.assert_allclose(world_from_camera[:3, 3], pose.eye_world(pelvis), atol=1e-4)
    finally:
        sim.close()

    sim = make_backend("mujoco", RobotModel.default(), Terrain.flat())
    try:
        for name, pose in CAMERA_VIEWS.items():
            try:
                sim.render(64, 48, name)
            except DependencyError as exc:
                pytest.skip(f"no OpenGL context for MuJoCo offscreen rendering: {exc}")
            scene = sim._renderers[(64, 48)].scene
            eye = 0.5 * (scene.camera[0].pos + scene.camera[1].pos)  # the two (stereo) eyes
            pelvis = sim.mj_data.xpos[sim._pelvis_id]
            np.testing.assert_allclose(eye, pose.eye_world(pelvis), atol=1e-3)
    finally:
        sim.close()


def test_unknown_camera_view_is_rejected() -> None:
    from rollwalk.errors import ConfigError
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario("stand")
    config = scenario.defaults()
    config.video.view = "top"
    with pytest.raises(ConfigError, match="video.view='top'"):
        scenario.prepare(config)
    config = scenario.defaults()
    config.video.snapshot_span = "some-steps"
    with pytest.raises(ConfigError, match="video.snapshot_span='some-steps'"):
        scenario.prepare(config)
