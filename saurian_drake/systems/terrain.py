"""Terrain: its configs (a scenario's `terrain`), its height profile z(x) and its geometry.

Every terrain is a sequence of straight segments (x0, z0) -> (x1, z1) along
the walk; a stair is a jump between two level segments. Each segment becomes
one box welded to the world (collision and visual) whose top face is the
segment, so the contact geometry and `height(x)` describe the same ground.
"""

import bisect
import dataclasses
import math
import typing

import numpy as np
from pydrake.geometry import Box, ProximityProperties
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from saurian_drake.systems.fields import non_negative, positive


@dataclasses.dataclass
class Flat:
    """Level ground at height 0."""


@dataclasses.dataclass
class Slope:
    # Inclination (rad); positive is uphill in the walking direction.
    angle_rad: float = 0.0
    # Horizontal length of this slope (m).
    length_m: float = positive(0.5)
    # Height change at the start of this slope, a stair edge (m); + is up.
    height_m: float = 0.0


@dataclasses.dataclass
class Slopes:
    """Level ground until start_x_m, then the slopes in order, then level.

    A slope may start with a height change (`height_m`), so one walk can have
    both slopes and stairs.
    """

    segments: typing.List[Slope] = dataclasses.field(default_factory=list)
    # Where the first slope starts (m).
    start_x_m: float = 0.5


@dataclasses.dataclass
class Step:
    # Height change at the start of this step (m); positive is up.
    height_m: float = 0.0
    # Horizontal length of the step's tread (m).
    length_m: float = positive(0.3)


@dataclasses.dataclass
class Stairs:
    """Level ground until start_x_m, then steps up or down, then level."""

    steps: typing.List[Step] = dataclasses.field(default_factory=list)
    # Where the first height change is (m).
    start_x_m: float = 0.5


@dataclasses.dataclass
class Rough:
    """Seeded random ground: a piecewise-linear profile of random heights."""

    # Seed of the random heights (the same seed gives the same ground).
    seed: int = 0
    # Heights are uniform in [-amplitude_m, amplitude_m].
    amplitude_m: float = non_negative(0.005)
    # Horizontal distance between the profile's vertices (m).
    segment_length_m: float = positive(0.1)
    # Where the rough part starts, and its length (m).
    start_x_m: float = 0.5
    length_m: float = positive(5.0)


# A scenario's `terrain`, chosen by its tag: `!Flat {}`, `!Slopes {...}`, ...
Terrain = typing.Union[Flat, Slopes, Stairs, Rough]

# How far the ground extends behind the start and beyond the last feature (m).
_BEHIND_M = 2.0
_AHEAD_M = 50.0
_THICKNESS_M = 0.2
_WIDTH_M = 0.4
_COLORS = (np.array([0.55, 0.5, 0.45, 1.0]), np.array([0.62, 0.57, 0.5, 1.0]))


@dataclasses.dataclass(frozen=True)
class TerrainProfile:
    """Segments as rows [x0, z0, x1, z1] (m), sorted and contiguous in x."""

    segments: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "_starts", self.segments[:, 0].tolist())
        object.__setattr__(self, "_rows", self.segments.tolist())

    def height(self, x) -> np.ndarray | float:
        """Ground height at x (m); at a stair edge, the height after it."""
        if isinstance(x, float):  # the per-step path: no array overhead
            i = min(max(bisect.bisect_right(self._starts, x) - 1, 0), len(self._starts) - 1)
            x0, z0, x1, z1 = self._rows[i]
            return z0 + (z1 - z0) * (x - x0) / (x1 - x0)
        x = np.asarray(x, float)
        s = self.segments
        i = np.clip(np.searchsorted(s[:, 0], x, side="right") - 1, 0, len(s) - 1)
        x0, z0, x1, z1 = s[i].T
        z = z0 + (z1 - z0) * (x - x0) / (x1 - x0)
        return float(z) if z.ndim == 0 else z

    def slope(self, x) -> float:
        """Inclination of the ground at x (rad)."""
        x0, z0, x1, z1 = self.segments[
            max(0, int(np.searchsorted(self.segments[:, 0], x, side="right")) - 1)
        ]
        return math.atan2(z1 - z0, x1 - x0)


def _from_vertices(xs, zs) -> np.ndarray:
    return np.column_stack([xs[:-1], zs[:-1], xs[1:], zs[1:]])


def make_profile(terrain: Terrain) -> TerrainProfile:
    """The height profile of a scenario's terrain."""
    if isinstance(terrain, Flat):
        return TerrainProfile(np.array([[-_BEHIND_M, 0.0, _AHEAD_M, 0.0]]))
    if isinstance(terrain, (Slopes, Stairs)):
        rows = [[-_BEHIND_M, 0.0, terrain.start_x_m, 0.0]]
        x, z = terrain.start_x_m, 0.0
        pieces = (
            [(s.height_m, s.length_m, s.angle_rad) for s in terrain.segments]
            if isinstance(terrain, Slopes)
            else [(s.height_m, s.length_m, 0.0) for s in terrain.steps]
        )
        for height, length, angle in pieces:
            z += height
            rise = length * math.tan(angle)
            rows.append([x, z, x + length, z + rise])
            x, z = x + length, z + rise
        rows.append([x, z, x + _AHEAD_M, z])
        return TerrainProfile(np.array(rows))
    if isinstance(terrain, Rough):
        rng = np.random.default_rng(terrain.seed)
        n = max(1, int(round(terrain.length_m / terrain.segment_length_m)))
        inner = terrain.start_x_m + terrain.segment_length_m * np.arange(1, n)
        xs = np.concatenate(
            [[-_BEHIND_M, terrain.start_x_m], inner, [terrain.start_x_m + terrain.length_m]]
        )
        zs = np.concatenate(
            [[0.0, 0.0], rng.uniform(-terrain.amplitude_m, terrain.amplitude_m, n - 1), [0.0]]
        )
        xs = np.append(xs, xs[-1] + _AHEAD_M)
        zs = np.append(zs, 0.0)
        return TerrainProfile(_from_vertices(xs, zs))
    raise TypeError(f"unknown terrain {terrain!r}")


def add_terrain(
    plant: MultibodyPlant, profile: TerrainProfile, properties: ProximityProperties
) -> list:
    """Welds one box per segment to the world; returns the collision ids."""
    ids = []
    for i, (x0, z0, x1, z1) in enumerate(profile.segments):
        length = math.hypot(x1 - x0, z1 - z0)
        pitch = -math.atan2(z1 - z0, x1 - x0)  # about +y: +z toward +x
        R = RotationMatrix.MakeYRotation(pitch)
        top_center = np.array([(x0 + x1) / 2, 0.0, (z0 + z1) / 2])
        X_WB = RigidTransform(R, top_center - R.multiply(np.array([0.0, 0.0, _THICKNESS_M / 2])))
        box = Box(length, _WIDTH_M, _THICKNESS_M)
        body = plant.world_body()
        ids.append(
            plant.RegisterCollisionGeometry(body, X_WB, box, f"terrain_{i}_collision", properties)
        )
        plant.RegisterVisualGeometry(body, X_WB, box, f"terrain_{i}_visual", _COLORS[i % 2])
    return ids
