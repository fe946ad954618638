"""Build the simulator terrain of a scenario from its configuration (dm_control-style arena)."""

from __future__ import annotations

from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim.terrain import Box, Terrain, Trench, perlin_heightfield


def _span(side: str, inner: float, outer: float) -> tuple[float, float]:
    """World y-interval [m] on ``side`` of the centre line between |y| = inner and |y| = outer."""
    return (inner, outer) if side == "left" else (-outer, -inner)


def build_terrain(config: ScenarioConfig) -> Terrain:
    """The ground, heightfield, obstacle box, barrier wall and trench the config asks for."""
    heightfield = None
    if config.terrain.kind == "perlin":
        t = config.terrain
        heightfield = perlin_heightfield(
            t.max_height,
            config.seed if t.seed < 0 else t.seed,
            size_x=t.size_x,
            size_y=t.size_y,
            resolution=t.resolution,
            centre_xy=(0.5 * t.size_x - 2.0, 0.0),
            flat_start_radius=t.flat_start_radius,
        )
    boxes = []
    if config.obstacle.enabled:
        o = config.obstacle
        y0, y1 = _span(o.side, o.inner_edge_y, o.inner_edge_y + o.size_y)
        boxes.append(
            Box(
                "obstacle",
                (o.distance + 0.5 * o.size_x, 0.5 * (y0 + y1), 0.5 * o.height),
                (o.size_x, o.size_y, o.height),
            )
        )
    if config.barrier.enabled:
        b = config.barrier
        # The wall reaches ``overlap`` past the centre line from ``side``: the robot must step away.
        y0, y1 = _span(b.side, -b.overlap, b.width - b.overlap)
        boxes.append(
            Box(
                "barrier",
                (b.distance + 0.5 * b.thickness, 0.5 * (y0 + y1), 0.5 * b.height),
                (b.thickness, y1 - y0, b.height),
            )
        )
    trench = None
    if config.trench.enabled:
        tr = config.trench
        y0, y1 = _span(tr.side, tr.inner_edge_y, tr.inner_edge_y + tr.lateral_extent)
        trench = Trench(tr.distance, tr.width, tr.depth, y0, y1)
    return Terrain(friction=config.friction, heightfield=heightfield, boxes=tuple(boxes), trench=trench)
