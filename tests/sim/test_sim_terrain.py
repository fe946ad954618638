"""Terrain parts: Perlin heightfield, boxes, trench slabs, height queries, backend factory."""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.errors import ConfigError
from rollwalk.robot.model import RobotModel
from rollwalk.sim import SimConfig, make_backend
from rollwalk.sim.terrain import Box, Heightfield, Terrain, Trench, perlin_heightfield


def test_perlin_reaches_requested_max_height_and_starts_at_zero() -> None:
    for max_height in (0.02, 0.08, 0.3):
        field = perlin_heightfield(max_height, seed=3)
        assert field.heights.max() == pytest.approx(max_height, abs=1e-12)
        assert field.heights.min() == pytest.approx(0.0, abs=1e-12)


def test_perlin_is_deterministic_per_seed_and_differs_across_seeds() -> None:
    a = perlin_heightfield(0.08, seed=7)
    b = perlin_heightfield(0.08, seed=7)
    c = perlin_heightfield(0.08, seed=8)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert np.abs(a.heights - c.heights).max() > 0.01  # [m]


def test_perlin_is_rough_but_smooth() -> None:
    field = perlin_heightfield(0.08, seed=1, resolution=0.05)
    # rough: a good part of the area is well above the ground
    assert np.mean(field.heights > 0.02) > 0.3
    # smooth at the grid scale: no cliff between neighbouring points (slope < 1)
    assert np.abs(np.diff(field.heights, axis=1)).max() < 0.05
    assert np.abs(np.diff(field.heights, axis=0)).max() < 0.05


def test_perlin_flat_start_zone() -> None:
    field = perlin_heightfield(0.08, seed=2, flat_start_radius=0.75, resolution=0.05)
    xs = field.x_min + np.linspace(0.0, field.size_x, field.ncol)
    ys = field.y_min + np.linspace(0.0, field.size_y, field.nrow)
    radius = np.hypot(xs[None, :], ys[:, None])
    assert np.all(field.heights[radius <= 0.75] == 0.0)
    assert field.heights[radius > 1.5].max() > 0.02  # outside the zone it is rough
    inner = np.linspace(-0.5, 0.5, 11)  # between grid points, a cell away from the edge
    assert np.all(
        field.height_at(inner[:, None], inner[None, :]) * (np.hypot(inner[:, None], inner[None, :]) <= 0.65)
        == 0
    )


def test_perlin_falls_to_the_ground_at_its_border() -> None:
    field = perlin_heightfield(0.08, seed=5, edge_blend=0.5)
    for border in (field.heights[0], field.heights[-1], field.heights[:, 0], field.heights[:, -1]):
        np.testing.assert_array_equal(border, 0.0)
    no_blend = perlin_heightfield(0.08, seed=5, edge_blend=0.0)
    assert np.abs(no_blend.heights[:, -1]).max() > 0.005


def test_heightfield_height_at_is_bilinear_and_exact_on_grid() -> None:
    heights = np.array([[0.0, 1.0], [2.0, 3.0]])  # rows along y, columns along x
    field = Heightfield(heights, size_x=2.0, size_y=4.0, centre_xy=(1.0, 0.0))
    assert field.height_at(0.0, -2.0) == pytest.approx(0.0)
    assert field.height_at(2.0, -2.0) == pytest.approx(1.0)
    assert field.height_at(0.0, 2.0) == pytest.approx(2.0)
    assert field.height_at(1.0, 0.0) == pytest.approx(1.5)
    assert field.height_at(5.0, 0.0) == 0.0  # outside


def test_terrain_height_at_boxes_and_trench() -> None:
    terrain = Terrain(
        boxes=(Box("obstacle", (2.0, 0.1, 0.04), (0.5, 0.5, 0.08)),), trench=Trench(4.0, 0.3, 0.25, -0.5, 0.0)
    )
    assert terrain.height_at(0.0, 0.0) == 0.0
    assert terrain.height_at(2.1, 0.2) == pytest.approx(0.08)
    assert terrain.height_at(4.1, -0.2) == pytest.approx(-0.25)
    assert terrain.height_at(4.1, 0.2) == 0.0  # beside the trench
    heights = terrain.height_at(np.array([0.0, 2.0, 4.15]), np.array([0.0, 0.0, -0.1]))
    np.testing.assert_allclose(heights, [0.0, 0.08, -0.25])


def test_trench_floor_slabs_tile_the_ground_around_the_gap() -> None:
    terrain = Terrain.with_trench(1.0, 0.4, 0.3, -0.5, 0.1)
    slabs = terrain.floor_slabs()
    floor = [s for s in slabs if s.name == "floor"]
    assert len(floor) == 4 and sum(s.name == "trench" for s in slabs) == 1
    for slab in floor:  # top at z = 0
        assert slab.centre_world[2] + 0.5 * slab.size[2] == pytest.approx(0.0)
    area = sum(s.size[0] * s.size[1] for s in floor)
    side = 2 * terrain.floor_half_extent
    assert area == pytest.approx(side * side - 0.4 * 0.6)
    assert Terrain.flat().floor_slabs() == []


def test_terrain_validation() -> None:
    with pytest.raises(ConfigError):
        Box("floor", (0, 0, 0), (1, 1, 1))
    with pytest.raises(ConfigError):
        Terrain(boxes=(Box("a", (0, 0, 0), (1, 1, 1)), Box("a", (1, 0, 0), (1, 1, 1))))
    with pytest.raises(ConfigError):
        perlin_heightfield(0.0, seed=1)
    with pytest.raises(ConfigError):
        Terrain(heightfield=perlin_heightfield(0.05, 1), trench=Trench(1.0, 0.3, 0.2))


def test_make_backend_rejects_unknown_names_and_bad_timesteps() -> None:
    with pytest.raises(ConfigError, match="mujoco, pybullet"):
        make_backend("gazebo", robot=None, terrain=Terrain.flat())  # type: ignore[arg-type]
    robot = RobotModel.default()
    for name in ("mujoco", "pybullet"):
        for dt in (0.0, -0.001, 0.05):
            with pytest.raises(ConfigError, match="physics_dt"):
                make_backend(name, robot, Terrain.flat(), SimConfig(physics_dt=dt))
