"""Terrain: what the robot rolls on, composed of small parts that both simulators build.

A :class:`Terrain` is flat ground (an infinite plane at z = 0) plus, optionally,

* a :class:`Heightfield` (e.g. Perlin noise from :func:`perlin_heightfield`) lying on the ground,
  heights in ``[0, max_height]``;
* :class:`Box` obstacles (the 0.5 x 0.5 x 0.08 m box, high walls and barriers);
* a :class:`Trench`: a gap across the ground. The floor is then built from box slabs whose top is
  at z = 0 around the gap (instead of an infinite plane), with the trench bottom at ``-depth``.

Names that contacts report (``Contact.other``): ``"floor"`` (plane or slabs), ``"terrain"``
(heightfield), ``"trench"`` (the trench bottom) and each box's own ``name``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rollwalk.errors import ConfigError

#: What ``Contact.other`` says for the ground; box names must differ from these.
GROUND_NAMES = ("floor", "terrain", "trench")
RESERVED_NAMES = GROUND_NAMES


# ---------------------------------------------------------------------- heightfield
@dataclass(frozen=True, eq=False)
class Heightfield:
    """A regular grid of ground heights, centred at ``centre_xy``.

    ``heights[i, j]`` is the height [m] at ``y = y_min + i * dy`` and ``x = x_min + j * dx``
    (rows along y, columns along x; ``dx = size_x / (ncol - 1)``). Between grid points the
    surface is bilinear here; the simulators triangulate it, so :meth:`height_at` is exact at
    the grid points and within a fraction of a grid cell's height change elsewhere.
    """

    heights: np.ndarray  # (nrow, ncol) [m], all >= 0
    size_x: float  # [m] full extent along x
    size_y: float  # [m] full extent along y
    centre_xy: tuple[float, float] = (0.0, 0.0)  # [m] world position of the grid centre

    def __post_init__(self) -> None:
        h = np.asarray(self.heights, dtype=float)
        if h.ndim != 2 or min(h.shape) < 2:
            raise ConfigError(f"heightfield heights must be a 2-D grid of at least 2x2, got {h.shape}")
        if not np.all(np.isfinite(h)) or h.min() < 0.0:
            raise ConfigError("heightfield heights must be finite and >= 0")
        if self.size_x <= 0 or self.size_y <= 0:
            raise ConfigError("heightfield size_x and size_y must be > 0")
        h.setflags(write=False)
        object.__setattr__(self, "heights", h)

    @property
    def nrow(self) -> int:
        return self.heights.shape[0]

    @property
    def ncol(self) -> int:
        return self.heights.shape[1]

    @property
    def max_height(self) -> float:
        """[m] highest point of the grid."""
        return float(self.heights.max())

    @property
    def x_min(self) -> float:
        return self.centre_xy[0] - 0.5 * self.size_x

    @property
    def y_min(self) -> float:
        return self.centre_xy[1] - 0.5 * self.size_y

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Bilinear height [m] at world (x, y); 0 outside the grid."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        col = (x - self.x_min) / self.size_x * (self.ncol - 1)
        row = (y - self.y_min) / self.size_y * (self.nrow - 1)
        inside = (col >= 0) & (col <= self.ncol - 1) & (row >= 0) & (row <= self.nrow - 1)
        c0 = np.clip(np.floor(col).astype(int), 0, self.ncol - 2)
        r0 = np.clip(np.floor(row).astype(int), 0, self.nrow - 2)
        fc = np.clip(col - c0, 0.0, 1.0)
        fr = np.clip(row - r0, 0.0, 1.0)
        h = self.heights
        top = h[r0, c0] * (1 - fc) + h[r0, c0 + 1] * fc
        bottom = h[r0 + 1, c0] * (1 - fc) + h[r0 + 1, c0 + 1] * fc
        return np.where(inside, top * (1 - fr) + bottom * fr, 0.0)


def _fade(t: np.ndarray) -> np.ndarray:
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)  # Perlin's quintic 6t^5 - 15t^4 + 10t^3


def _gradient_noise(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, period: int) -> np.ndarray:
    """Classic 2-D Perlin (gradient) noise in about [-0.7, 0.7] at lattice coordinates (x, y).

    Unit gradients at the integer lattice points (random, tiled with ``period``); each point
    blends the four corner dot products with the quintic fade.
    """
    angles = rng.uniform(0.0, 2.0 * np.pi, size=(period, period))
    grad = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (period, period, 2)
    x0 = np.floor(x).astype(int)
    y0 = np.floor(y).astype(int)
    fx = x - x0
    fy = y - y0

    def corner(dx: int, dy: int) -> np.ndarray:
        g = grad[(x0 + dx) % period, (y0 + dy) % period]
        return g[..., 0] * (fx - dx) + g[..., 1] * (fy - dy)

    u = _fade(fx)
    w = _fade(fy)
    n0 = corner(0, 0) * (1 - u) + corner(1, 0) * u
    n1 = corner(0, 1) * (1 - u) + corner(1, 1) * u
    return n0 * (1 - w) + n1 * w


def perlin_heightfield(
    max_height: float,
    seed: int,
    size_x: float = 20.0,
    size_y: float = 8.0,
    resolution: float = 0.05,
    *,
    centre_xy: tuple[float, float] | None = None,
    wavelength: float = 1.5,
    octaves: int = 3,
    persistence: float = 0.5,
    flat_start_radius: float = 0.6,
    flat_start_blend: float = 1.0,
    edge_blend: float = 0.5,
) -> Heightfield:
    """Perlin-noise terrain: heights [m] in ``[0, max_height]``, reaching both ends exactly.

    ``octaves`` layers of gradient noise, the first with feature ``wavelength`` [m], each next
    one at twice the frequency and ``persistence`` times the amplitude; the sum is rescaled to
    ``[0, max_height]``. Within ``flat_start_radius`` [m] of the world origin the ground is level
    at 0 (so the robot starts on flat ground, with ``RobotModel.nominal_configuration()``),
    blending smoothly into the noise over ``flat_start_blend`` [m] (the noise averages about
    ``max_height / 2``, so the start zone is a shallow dip that the robot rolls out of).
    Likewise the heights fall smoothly to 0 within ``edge_blend`` [m] of the grid's border, so
    that leaving the field is no cliff. The result is rescaled again so that the maximum is
    ``max_height``.

    ``resolution`` [m] is the grid spacing; by default the grid starts 2 m behind the origin
    (``centre_xy = (size_x / 2 - 2, 0)``). Deterministic for a given ``seed``.
    """
    if not max_height > 0.0:
        raise ConfigError(f"max_height must be > 0 [m], got {max_height}")
    if resolution <= 0 or size_x <= resolution or size_y <= resolution:
        raise ConfigError("need 0 < resolution < size_x, size_y")
    if octaves < 1 or wavelength <= 0:
        raise ConfigError("need octaves >= 1 and wavelength > 0")
    if centre_xy is None:
        centre_xy = (0.5 * size_x - 2.0, 0.0)
    ncol = int(round(size_x / resolution)) + 1
    nrow = int(round(size_y / resolution)) + 1
    xs = centre_xy[0] - 0.5 * size_x + np.linspace(0.0, size_x, ncol)
    ys = centre_xy[1] - 0.5 * size_y + np.linspace(0.0, size_y, nrow)
    x, y = np.meshgrid(xs, ys)  # (nrow, ncol)

    rng = np.random.default_rng(seed)
    period = 256
    noise = np.zeros_like(x)
    amplitude, frequency = 1.0, 1.0 / wavelength
    for _ in range(octaves):
        offset = rng.uniform(0.0, period, size=2)  # decorrelates octaves and seeds
        noise += amplitude * _gradient_noise(
            x * frequency + offset[0], y * frequency + offset[1], rng, period
        )
        amplitude *= persistence
        frequency *= 2.0
    span = noise.max() - noise.min()
    heights = (noise - noise.min()) / span if span > 0 else np.zeros_like(noise)

    if flat_start_radius > 0 or flat_start_blend > 0:
        r = np.hypot(x, y)
        t = np.clip((r - flat_start_radius) / max(flat_start_blend, 1e-9), 0.0, 1.0)
        heights = heights * _fade(t)
    if edge_blend > 0:
        to_edge = np.minimum(
            np.minimum(x - xs[0], xs[-1] - x), np.minimum(y - ys[0], ys[-1] - y)
        )  # [m] distance to the border
        heights = heights * _fade(np.clip(to_edge / edge_blend, 0.0, 1.0))
    if heights.max() <= 0:
        raise ConfigError("the flat start zone and the edge blend cover the whole heightfield")
    heights = heights * (max_height / heights.max())
    return Heightfield(heights=heights, size_x=size_x, size_y=size_y, centre_xy=tuple(centre_xy))


# ---------------------------------------------------------------------- boxes and trench
@dataclass(frozen=True)
class Box:
    """A static box: obstacle, wall or barrier."""

    name: str  # reported by contacts; not one of "floor", "terrain", "trench"
    centre_world: tuple[float, float, float]  # [m]
    size: tuple[float, float, float]  # [m] full extents along world x, y, z
    yaw: float = 0.0  # [rad] rotation about world z
    friction: float | None = None  # None: the ground friction

    def __post_init__(self) -> None:
        if self.name in RESERVED_NAMES or not self.name:
            raise ConfigError(f"box name {self.name!r} is empty or reserved {RESERVED_NAMES}")
        if len(self.size) != 3 or min(self.size) <= 0:
            raise ConfigError(f"box {self.name!r}: size must be three positive extents, got {self.size}")

    @property
    def top_z(self) -> float:
        return self.centre_world[2] + 0.5 * self.size[2]

    def contains_xy(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Whether world points (x, y) lie inside the box's footprint."""
        dx = np.asarray(x) - self.centre_world[0]
        dy = np.asarray(y) - self.centre_world[1]
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        local_x = c * dx + s * dy
        local_y = -s * dx + c * dy
        return (np.abs(local_x) <= 0.5 * self.size[0]) & (np.abs(local_y) <= 0.5 * self.size[1])


@dataclass(frozen=True)
class Trench:
    """A gap in the ground across x ∈ [x_start, x_start + width], y ∈ [y_min, y_max]."""

    x_start: float  # [m]
    width: float  # [m] along x
    depth: float  # [m] the trench bottom is at z = -depth
    y_min: float = -0.5  # [m] lateral extent of the gap
    y_max: float = 0.5  # [m]

    def __post_init__(self) -> None:
        if self.width <= 0 or self.depth <= 0 or self.y_max <= self.y_min:
            raise ConfigError(f"trench needs width > 0, depth > 0, y_max > y_min: {self}")

    @property
    def x_end(self) -> float:
        return self.x_start + self.width

    def contains_xy(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        x, y = np.asarray(x), np.asarray(y)
        return (x > self.x_start) & (x < self.x_end) & (y > self.y_min) & (y < self.y_max)


@dataclass(frozen=True)
class Slab:
    """One static box the backends build (the floor around a trench, the trench bottom)."""

    name: str  # "floor" or "trench"
    centre_world: tuple[float, float, float]
    size: tuple[float, float, float]


# ---------------------------------------------------------------------- terrain
@dataclass(frozen=True)
class Terrain:
    """Ground, heightfield, boxes and trench; build one with the factories below."""

    friction: float | None = None  # ground μ; None: ``SimConfig.friction``
    heightfield: Heightfield | None = None
    boxes: tuple[Box, ...] = ()
    trench: Trench | None = None
    floor_half_extent: float = 50.0  # [m] half side of the floor (slabs; the plane's drawing)
    floor_thickness: float = 0.5  # [m] of the slabs when a trench is present

    def __post_init__(self) -> None:
        names = [b.name for b in self.boxes]
        if len(set(names)) != len(names):
            raise ConfigError(f"box names must be unique, got {names}")
        if self.trench is not None and self.heightfield is not None:
            raise ConfigError("a terrain cannot have both a trench and a heightfield")
        if self.friction is not None and not self.friction > 0:
            raise ConfigError(f"friction must be > 0, got {self.friction}")
        if self.trench is not None and self.floor_thickness <= 0:
            raise ConfigError("floor_thickness must be > 0")

    # ------------------------------------------------------------------ factories
    @classmethod
    def flat(cls, friction: float | None = None) -> Terrain:
        """Level ground at z = 0."""
        return cls(friction=friction)

    @classmethod
    def perlin(cls, max_height: float, seed: int, **heightfield_options: float) -> Terrain:
        """Level ground plus a Perlin heightfield (see :func:`perlin_heightfield`)."""
        return cls(heightfield=perlin_heightfield(max_height, seed, **heightfield_options))

    @classmethod
    def with_obstacle_box(
        cls, x: float, y: float, size: tuple[float, float, float] = (0.5, 0.5, 0.08), name: str = "obstacle"
    ) -> Terrain:
        """Flat ground with one box (default the paper's 0.5 x 0.5 x 0.08 m) standing at (x, y)."""
        return cls(boxes=(Box(name, (x, y, 0.5 * size[2]), size),))

    @classmethod
    def with_trench(cls, x_start: float, width: float, depth: float, y_min: float, y_max: float) -> Terrain:
        """Flat ground with a trench across x ∈ [x_start, x_start + width], y ∈ [y_min, y_max]."""
        return cls(trench=Trench(x_start, width, depth, y_min, y_max))

    # ------------------------------------------------------------------ queries
    def ground_friction(self, default: float) -> float:
        return default if self.friction is None else self.friction

    def floor_slabs(self) -> list[Slab]:
        """Box slabs making the floor around the trench and its bottom (empty without a trench)."""
        t = self.trench
        if t is None:
            return []
        half, thick = self.floor_half_extent, self.floor_thickness
        z = -0.5 * thick
        slabs: list[Slab] = []

        def add(name: str, x0: float, x1: float, y0: float, y1: float, zc: float = z) -> None:
            if x1 - x0 > 1e-9 and y1 - y0 > 1e-9:
                slabs.append(Slab(name, (0.5 * (x0 + x1), 0.5 * (y0 + y1), zc), (x1 - x0, y1 - y0, thick)))

        add("floor", -half, t.x_start, -half, half)  # behind the trench
        add("floor", t.x_end, half, -half, half)  # beyond it
        add("floor", t.x_start, t.x_end, -half, t.y_min)  # beside it (right)
        add("floor", t.x_start, t.x_end, t.y_max, half)  # beside it (left)
        add("trench", t.x_start, t.x_end, t.y_min, t.y_max, -t.depth - 0.5 * thick)
        return slabs

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Top surface height [m] at world (x, y): floor, trench, heightfield and box tops.

        Broadcasts over array inputs; returns a float for scalar inputs.
        """
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        h = np.zeros(x.shape)
        if self.trench is not None:
            h = np.where(self.trench.contains_xy(x, y), -self.trench.depth, h)
        if self.heightfield is not None:
            h = np.maximum(h, self.heightfield.height_at(x, y))
        for box in self.boxes:
            h = np.where(box.contains_xy(x, y), np.maximum(h, box.top_z), h)
        return float(h) if h.ndim == 0 else h

    def describe(self) -> str:
        """One line for logs."""
        parts = ["flat ground"]
        if self.heightfield is not None:
            parts.append(f"heightfield max {self.heightfield.max_height:.3f} m")
        if self.trench is not None:
            parts.append(f"trench x {self.trench.x_start:.2f}+{self.trench.width:.2f} m")
        parts += [f"box {b.name!r}" for b in self.boxes]
        return ", ".join(parts)


__all__ = ["GROUND_NAMES", "Box", "Heightfield", "Slab", "Terrain", "Trench", "perlin_heightfield"]
