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
