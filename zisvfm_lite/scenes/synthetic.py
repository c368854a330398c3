"""Seeded synthetic RGB-D scenes with exact instance labels (the bundled scenes in ``data/``).

A tiny analytic ray caster: one ray per pixel through a pinhole camera (fx = fy = 570,
cx = 319.5, cy = 239.5 at 640x480), intersected in closed form with boxes, cylinders,
spheres, ellipsoids and planes; the nearest hit (a z-buffer) gives the depth and the
instance label, so the labels are exact by construction. Shading is Lambert with one
directional light, cast shadows and an ambient term; every object has its own colour and
a solid texture (stripes, checks, value noise, wood) so that RGB carries edges that depth
lacks (two stacked boxes of the same size, a card 2 mm thick) and depth carries edges that
RGB lacks (a box painted like the table).

Bundled scenes (each exercises a part of the paper):

* ``tabletop_stacked``: boxes, cylinders and spheres on a table, a box stacked on a box and
  objects touching (union masks of Algorithm 1, occlusion / stacking failure cases, Sec. IV-E).
* ``cabinet_two_levels``: a cabinet with objects on two shelves and an open drawer below
  (hierarchical scenes in the spirit of HIOD, Sec. IV-B).
* ``tabletop_structured_light``: a tabletop seen by a simulated structured-light camera:
  projector shadows (holes beside object edges), disparity quantisation and noise growing
  with depth squared, dropouts at depth edges and on a reflective bag (Sec. IV-E, row 3).
* ``flat_and_thin``: a pen, a card, a book lying flat, two cereal boxes stacked flat, a long
  keyboard-like box and a box painted like the table (Sec. IV-E, rows 2 and 4).
* ``floor_clutter``: a dozen small objects on the floor, OCID-style, placed at random from the
  seed, some touching.

Regenerate them (bit for bit) with::

    python -m zisvfm_lite.scenes.synthetic --regenerate            # rewrites data/
    python -m zisvfm_lite.scenes.synthetic --check                 # regenerates in memory, compares
    python -m zisvfm_lite.scenes.synthetic --recipe floor_clutter --seed 7 --out /tmp/mine

or call :func:`regenerate_bundled` / :func:`generate_scene`.

Reproducibility: the per-pixel arithmetic uses only +, -, *, /, sqrt, floor, min and max
(IEEE-exact in numpy on every platform), never sin / cos / exp / pow (whose last bit can
differ between libm / SIMD builds), and no BLAS reductions. Angles are turned into cos / sin
by a fixed Taylor series in plain Python floats. Random numbers come from the raw 64-bit
output of numpy's PCG64 bit generator, whose stream is stable across numpy versions,
converted with exact integer and float operations. Depth is quantised to whole millimetres
and colours to uint8 before writing.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .scene import Intrinsics, Scene, SceneSource, relabel_consecutive, save_scene

GENERATOR_VERSION = 1
WIDTH, HEIGHT = 640, 480
FX = FY = 570.0
CX, CY = 319.5, 239.5
_EPS = 1e-6          # minimum ray parameter counted as a hit (millimetres along a unit-z ray)
_SHADOW_OFFSET = 0.5  # mm, shadow and projector rays start this far off the surface


# --------------------------------------------------------------------------------------------
# Platform-independent scalar maths and random numbers
# --------------------------------------------------------------------------------------------

def _cos_sin_deg(degrees: float) -> tuple[float, float]:
    """cos and sin of an angle in degrees by a fixed Taylor series.

    Hand-written on purpose: ``math.cos`` may differ in the last bit between C libraries,
    which could flip a pixel of a bundled scene on another machine.
    """
    degrees = float(degrees) - 360.0 * round(float(degrees) / 360.0)
    exact = {0.0: (1.0, 0.0), 90.0: (0.0, 1.0), -90.0: (0.0, -1.0), 180.0: (-1.0, 0.0), -180.0: (-1.0, 0.0)}
    if degrees in exact:
        return exact[degrees]
    x = degrees * (3.141592653589793 / 180.0)
    x2 = x * x
    cos_term, sin_term = 1.0, x
    cos_sum, sin_sum = 1.0, x
    for k in range(1, 30):
        cos_term = -cos_term * x2 / ((2 * k - 1) * (2 * k))
        sin_term = -sin_term * x2 / ((2 * k) * (2 * k + 1))
        cos_sum += cos_term
        sin_sum += sin_term
    return cos_sum, sin_sum


def _normalize(v) -> tuple[float, float, float]:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


class _Rand:
    """Uniform random numbers from PCG64's raw 64-bit stream (stable across numpy versions)."""

    def __init__(self, seed: int):
        self._bits = np.random.PCG64(np.random.SeedSequence(int(seed)))

    def random(self, size=None):
        n = 1 if size is None else int(np.prod(size))
        raw = self._bits.random_raw(n)
        values = (raw >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)  # exact: < 2**53
        return float(values[0]) if size is None else values.reshape(size)

    def uniform(self, low: float, high: float, size=None):
        u = self.random(size)
        return low + (high - low) * u

    def integer(self, low: int, high: int) -> int:
        """One integer in [low, high)."""
        return low + min(int(self.random() * (high - low)), high - low - 1)

    def normal(self, size):
        """Approximately standard normal (Irwin-Hall sum of 4 uniforms, exact arithmetic)."""
        total = self.random(size) + self.random(size) + self.random(size) + self.random(size)
        return (total - 2.0) * math.sqrt(3.0)

    def permutation(self, n: int) -> list[int]:
        order = list(range(n))
        for i in range(n - 1, 0, -1):
            j = self.integer(0, i + 1)
            order[i], order[j] = order[j], order[i]
        return order


def _hash_noise(ix, iy, iz, seed: int) -> np.ndarray:
    """A value in [0, 1) per integer lattice point (uint32 hashing, wraps identically everywhere)."""
    with np.errstate(over="ignore"):
        h = (ix.astype(np.uint32) * np.uint32(0x8DA6B343)) ^ (iy.astype(np.uint32) * np.uint32(0xD8163841))
        h = h ^ (iz.astype(np.uint32) * np.uint32(0xCB1AB31F)) ^ np.uint32((seed * 0x165667B1) & 0xFFFFFFFF)
        h = h ^ (h >> np.uint32(13))
        h = h * np.uint32(0x5BD1E995)
        h = h ^ (h >> np.uint32(15))
    return (h >> np.uint32(8)).astype(np.float64) * (1.0 / 16777216.0)


def value_noise(x, y, z, cell: float, seed: int) -> np.ndarray:
    """Smooth 3-D value noise in [0, 1): hashed lattice values, trilinear with smoothstep weights."""
    gx, gy, gz = x / cell, y / cell, z / cell
    fx0, fy0, fz0 = np.floor(gx), np.floor(gy), np.floor(gz)
    ix, iy, iz = fx0.astype(np.int64), fy0.astype(np.int64), fz0.astype(np.int64)
    tx, ty, tz = gx - fx0, gy - fy0, gz - fz0
    tx, ty, tz = tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty), tz * tz * (3.0 - 2.0 * tz)
    out = np.zeros_like(gx)
    for dx in (0, 1):
        wx = tx if dx else 1.0 - tx
        for dy in (0, 1):
            wy = ty if dy else 1.0 - ty
            for dz in (0, 1):
                wz = tz if dz else 1.0 - tz
                out = out + wx * wy * wz * _hash_noise(ix + dx, iy + dy, iz + dz, seed)
    return out


# --------------------------------------------------------------------------------------------
# Materials and primitives
# --------------------------------------------------------------------------------------------

@dataclass
class Material:
    """Surface colour and solid texture (colours in display RGB, 0..1)."""

    color: tuple[float, float, float]
    color2: tuple[float, float, float] | None = None
    texture: str = "plain"         # plain | stripes | checker | noise | wood
    scale: float = 20.0            # stripe period / checker cell / noise cell, mm
    axis: int = 0                  # local axis of stripes / wood grain
    amount: float = 1.0            # blend weight of the secondary colour
    seed: int = 0                  # texture noise seed
    specular: float = 0.0          # strength of a Blinn-Phong highlight (shiny surfaces)
    reflective_holes: bool = False  # structured-light depth drops out on highlights / patches

    def albedo(self, lx, ly, lz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c1 = np.asarray(self.color, np.float64)
        c2 = np.asarray(self.color2 if self.color2 is not None else tuple(0.55 * c for c in self.color))
        coords = (lx, ly, lz)
        if self.texture == "plain":
            w = np.zeros_like(lx)
        elif self.texture == "stripes":
            w = (np.floor(coords[self.axis] / self.scale).astype(np.int64) & 1).astype(np.float64)
        elif self.texture == "checker":
            cells = (np.floor(lx / self.scale).astype(np.int64) + np.floor(ly / self.scale).astype(np.int64)
                     + np.floor(lz / self.scale).astype(np.int64))
            w = (cells & 1).astype(np.float64)
        elif self.texture == "noise":
            w = value_noise(lx, ly, lz, self.scale, self.seed)
        elif self.texture == "wood":
            wobble = value_noise(lx, ly, lz, 6.0 * self.scale, self.seed) * (2.5 * self.scale)
            grain = (coords[self.axis] + wobble) / self.scale
            frac = grain - np.floor(grain)
            w = 0.6 * frac * frac + 0.4 * value_noise(lx, ly, lz, 0.5 * self.scale, self.seed + 1)
        else:
            raise ValueError(f"texture: expected plain, stripes, checker, noise or wood, got {self.texture!r}")
        w = w * self.amount
        return tuple(c1[i] + (c2[i] - c1[i]) * w for i in range(3))


class _Primitive:
    material: Material

    def intersect(self, o, d) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def normal(self, p) -> tuple:  # pragma: no cover - interface
        raise NotImplementedError

    def local(self, p) -> tuple:  # pragma: no cover - interface
        raise NotImplementedError


class Plane(_Primitive):
    """Infinite plane through ``point`` with unit ``normal``."""

    def __init__(self, point, normal, material: Material):
        self.point, self.n, self.material = tuple(map(float, point)), _normalize(normal), material
        ref = (1.0, 0.0, 0.0) if abs(self.n[0]) < 0.9 else (0.0, 1.0, 0.0)
        self.u = _normalize(_cross(self.n, ref))
        self.v = _cross(self.n, self.u)

    def intersect(self, o, d):
        n, p = self.n, self.point
        denom = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
        num = n[0] * (p[0] - o[0]) + n[1] * (p[1] - o[1]) + n[2] * (p[2] - o[2])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        return np.where(np.isfinite(t) & (t > _EPS), t, np.inf)

    def normal(self, p):
        shape = np.shape(p[0])
        return tuple(np.full(shape, c) for c in self.n)

    def local(self, p):
        w = (p[0] - self.point[0], p[1] - self.point[1], p[2] - self.point[2])
        return (w[0] * self.u[0] + w[1] * self.u[1] + w[2] * self.u[2],
                w[0] * self.v[0] + w[1] * self.v[1] + w[2] * self.v[2],
                w[0] * self.n[0] + w[1] * self.n[1] + w[2] * self.n[2])


class _YawFrame:
    """A frame rotated by ``yaw`` degrees about the world z axis, centred at ``center``."""

    def _set_frame(self, center, yaw: float):
        self.center = tuple(map(float, center))
        self.cs, self.sn = _cos_sin_deg(yaw)

    def to_local_point(self, p):
        px, py, pz = p[0] - self.center[0], p[1] - self.center[1], p[2] - self.center[2]
        return (self.cs * px + self.sn * py, -self.sn * px + self.cs * py, pz)

    def to_local_dir(self, d):
        return (self.cs * d[0] + self.sn * d[1], -self.sn * d[0] + self.cs * d[1], d[2])

    def to_world_dir(self, v):
        return (self.cs * v[0] - self.sn * v[1], self.sn * v[0] + self.cs * v[1], v[2])

    def axis_world(self, k: int):
        return self.to_world_dir(tuple(1.0 if i == k else 0.0 for i in range(3)))

    def local(self, p):
        return self.to_local_point(p)


class Box(_YawFrame, _Primitive):
    """Box with half sizes ``half`` (x, y, z), rotated by ``yaw`` degrees about z."""

    def __init__(self, center, half, material: Material, yaw: float = 0.0):
        self._set_frame(center, yaw)
        self.half, self.material = tuple(map(float, half)), material

    def intersect(self, o, d):
        lo, ld = self.to_local_point(o), self.to_local_dir(d)
        tnear = np.full(np.broadcast(lo[0], ld[0]).shape, -np.inf)
        tfar = np.full_like(tnear, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            for k in range(3):
                inv = 1.0 / ld[k]
                t1 = (-self.half[k] - lo[k]) * inv
                t2 = (self.half[k] - lo[k]) * inv
                tnear = np.fmax(tnear, np.fmin(t1, t2))
                tfar = np.fmin(tfar, np.fmax(t1, t2))
        hit = (tnear <= tfar) & (tfar > _EPS)
        t = np.where(tnear > _EPS, tnear, tfar)
        return np.where(hit, t, np.inf)

    def bound(self):
        h = self.half
        return self.center, math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]) * 1.001 + 1.0

    def normal(self, p):
        lp = self.to_local_point(p)
        ratios = np.stack([np.abs(lp[k]) / self.half[k] for k in range(3)])
        axis = np.argmax(ratios, axis=0)
        ln = [np.where(axis == k, np.sign(lp[k]), 0.0) for k in range(3)]
        return self.to_world_dir(ln)


class Cylinder(_Primitive):
    """Closed cylinder: ``center``, ``radius``, ``half_length`` along the unit ``axis``."""

    def __init__(self, center, radius: float, half_length: float, material: Material, axis=(0.0, 0.0, 1.0)):
        self.center, self.r, self.hl, self.material = tuple(map(float, center)), float(radius), float(half_length), material
        self.a = _normalize(axis)
        ref = (1.0, 0.0, 0.0) if abs(self.a[0]) < 0.9 else (0.0, 0.0, 1.0)
        self.u = _normalize(_cross(self.a, ref))
        self.v = _cross(self.a, self.u)

    def _split(self, w):
        a = self.a
        wa = w[0] * a[0] + w[1] * a[1] + w[2] * a[2]
        return wa, (w[0] - wa * a[0], w[1] - wa * a[1], w[2] - wa * a[2])

    def intersect(self, o, d):
        c = self.center
        w = (o[0] - c[0], o[1] - c[1], o[2] - c[2])
        wa, wp = self._split(w)
        da, dp = self._split(d)
        A = dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2]
        B = wp[0] * dp[0] + wp[1] * dp[1] + wp[2] * dp[2]
        C = wp[0] * wp[0] + wp[1] * wp[1] + wp[2] * wp[2] - self.r * self.r
        disc = B * B - A * C
        root = np.sqrt(np.maximum(disc, 0.0))
        best = np.full(np.broadcast(A, wa).shape, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in ((-B - root) / A, (-B + root) / A):
                ok = (disc >= 0) & (A > 0) & (t > _EPS) & (np.abs(wa + t * da) <= self.hl)
                best = np.where(ok & (t < best), t, best)
            for end in (-self.hl, self.hl):
                t = (end - wa) / da
                rx, ry, rz = wp[0] + t * dp[0], wp[1] + t * dp[1], wp[2] + t * dp[2]
                ok = np.isfinite(t) & (t > _EPS) & (rx * rx + ry * ry + rz * rz <= self.r * self.r)
                best = np.where(ok & (t < best), t, best)
        return best

    def bound(self):
        return self.center, math.sqrt(self.r * self.r + self.hl * self.hl) * 1.001 + 1.0

    def normal(self, p):
        c = self.center
        wa, wp = self._split((p[0] - c[0], p[1] - c[1], p[2] - c[2]))
        radial = np.sqrt(wp[0] * wp[0] + wp[1] * wp[1] + wp[2] * wp[2])
        on_cap = np.abs(np.abs(wa) - self.hl) < np.abs(radial - self.r)
        safe = np.where(radial > 0, radial, 1.0)
        sign = np.sign(wa)
        return tuple(np.where(on_cap, sign * self.a[k], wp[k] / safe) for k in range(3))

    def local(self, p):
        c = self.center
        w = (p[0] - c[0], p[1] - c[1], p[2] - c[2])
        dot = lambda e: w[0] * e[0] + w[1] * e[1] + w[2] * e[2]  # noqa: E731
        return (dot(self.u), dot(self.v), dot(self.a))


class Ellipsoid(_YawFrame, _Primitive):
    """Ellipsoid with semi-axes ``radii`` (x, y, z) in a frame rotated by ``yaw`` about z."""

    def __init__(self, center, radii, material: Material, yaw: float = 0.0):
        self._set_frame(center, yaw)
        self.radii, self.material = tuple(map(float, radii)), material

    def intersect(self, o, d):
        lo, ld = self.to_local_point(o), self.to_local_dir(d)
        so = [lo[k] / self.radii[k] for k in range(3)]
        sd = [ld[k] / self.radii[k] for k in range(3)]
        A = sd[0] * sd[0] + sd[1] * sd[1] + sd[2] * sd[2]
        B = so[0] * sd[0] + so[1] * sd[1] + so[2] * sd[2]
        C = so[0] * so[0] + so[1] * so[1] + so[2] * so[2] - 1.0
        disc = B * B - A * C
        root = np.sqrt(np.maximum(disc, 0.0))
        t1, t2 = (-B - root) / A, (-B + root) / A
        t = np.where(t1 > _EPS, t1, t2)
        return np.where((disc >= 0) & (t > _EPS), t, np.inf)

    def bound(self):
        return self.center, max(self.radii) * 1.001 + 1.0

    def normal(self, p):
        lp = self.to_local_point(p)
        g = [lp[k] / (self.radii[k] * self.radii[k]) for k in range(3)]
        n = np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
        return self.to_world_dir([g[k] / n for k in range(3)])


class Sphere(Ellipsoid):
    """Sphere of ``radius`` at ``center``."""

    def __init__(self, center, radius: float, material: Material):
        super().__init__(center, (radius, radius, radius), material)
        self.radius = float(radius)


@dataclass
class SceneObject:
    """One labelled object (label > 0) or a piece of support / furniture (label 0)."""

    primitives: list
    label: int
    kind: str = ""


@dataclass
class SceneSpec:
    """Everything :func:`render` needs; recipes build one from a seed."""

    name: str
    recipe: str
    seed: int
    camera_position: tuple[float, float, float]
    camera_target: tuple[float, float, float]
    objects: list[SceneObject]
    light_direction: tuple[float, float, float] = (-0.35, -0.6, 1.0)
    ambient: float = 0.3
    sensor: str = "clean"            # clean | structured_light
    rgb_noise: int = 2               # +- integer sensor noise on each RGB channel
    description: str = ""
    exercises: list[str] = field(default_factory=list)
    width: int = WIDTH
    height: int = HEIGHT

    @property
    def intrinsics(self) -> Intrinsics:
        sx, sy = self.width / WIDTH, self.height / HEIGHT
        return Intrinsics(FX, FY, CX, CY).scaled(sx, sy)

    @property
    def designed_objects(self) -> int:
        return len({o.label for o in self.objects if o.label > 0})


# --------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------

def camera_frame(position, target) -> tuple[tuple, tuple, tuple]:
    """(right, down, forward) unit vectors of a camera at ``position`` looking at ``target``
    with world z up (OpenCV convention: x right, y down, z forward)."""
    forward = _normalize(tuple(t - p for t, p in zip(target, position)))
    right = _normalize(_cross(forward, (0.0, 0.0, 1.0)))
    down = _cross(forward, right)
    return right, down, forward


def _as_rays(o, d):
    # 0-d / 1-d float64 arrays, so a zero direction component divides to inf, not ZeroDivisionError.
    return tuple(np.asarray(c, np.float64) for c in o), tuple(np.asarray(c, np.float64) for c in d)


def _bounded_intersect(prim, o, d, n: int) -> np.ndarray:
    """``prim.intersect`` evaluated only on the rays that pass its bounding sphere (a speed-up
    only: the culled rays miss, and the kept ones get exactly the same elementwise arithmetic)."""
    bound = prim.bound() if hasattr(prim, "bound") else None
    if bound is None:
        return np.broadcast_to(prim.intersect(o, d), (n,))
    (cx, cy, cz), radius = bound
    wx, wy, wz = cx - o[0], cy - o[1], cz - o[2]
    proj = wx * d[0] + wy * d[1] + wz * d[2]
    dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    dist2 = wx * wx + wy * wy + wz * wz - proj * proj / dd
    near = np.broadcast_to(dist2 <= radius * radius, (n,))
    t = np.full(n, np.inf)
    if near.any():
        idx = np.flatnonzero(near)
        pick = lambda c: c if c.ndim == 0 else c[idx]  # noqa: E731
        t[idx] = prim.intersect(tuple(pick(c) for c in o), tuple(pick(c) for c in d))
    return t


def _first_hit(primitives, o, d):
    o, d = _as_rays(o, d)
    n = np.broadcast(o[0], d[0]).size
    t_best = np.full(n, np.inf)
    index = np.full(n, -1, np.int64)
    for k, prim in enumerate(primitives):
        t = _bounded_intersect(prim, o, d, n)
        closer = t < t_best
        t_best = np.where(closer, t, t_best)
        index[closer] = k
    return t_best, index


def _any_hit(primitives, o, d, t_max=None):
    o, d = _as_rays(o, d)
    n = np.broadcast(o[0], d[0]).size
    blocked = np.zeros(n, bool)
    for prim in primitives:
        t = _bounded_intersect(prim, o, d, n)
        blocked |= np.isfinite(t) if t_max is None else (t < t_max)
    return blocked


def render(spec: SceneSpec) -> dict[str, np.ndarray]:
    """Ray-cast ``spec``: returns rgb (H, W, 3) uint8, depth (H, W) uint16 mm, labels (H, W)
    int32 (consecutive 1..K, 0 = support) and ``depth_clean`` (float64, before the sensor model)."""
    rng = _Rand(spec.seed * 7919 + 17)
    h, w = spec.height, spec.width
    k = spec.intrinsics
    right, down, forward = camera_frame(spec.camera_position, spec.camera_target)
    u = np.tile(np.arange(w, dtype=np.float64), h)
    v = np.repeat(np.arange(h, dtype=np.float64), w)
    xn, yn = (u - k.cx) / k.fx, (v - k.cy) / k.fy
    # Ray directions with a unit forward component, so the ray parameter t *is* the camera z.
    d = tuple(right[i] * xn + down[i] * yn + forward[i] for i in range(3))
    o = tuple(float(c) for c in spec.camera_position)

    primitives, prim_labels = [], []
    for obj in spec.objects:
        for prim in obj.primitives:
            primitives.append(prim)
            prim_labels.append(obj.label)
    prim_labels = np.asarray(prim_labels, np.int64)

    t, index = _first_hit(primitives, o, d)
    hit = np.isfinite(t)
    labels = np.where(hit, prim_labels[np.maximum(index, 0)], 0)
    p = tuple(o[i] + np.where(hit, t, 0.0) * d[i] for i in range(3))

    n = [np.zeros(h * w) for _ in range(3)]
    albedo = [np.full(h * w, 0.5) for _ in range(3)]
    specular = np.zeros(h * w)
    reflective = np.zeros(h * w, bool)
    for kprim, prim in enumerate(primitives):
        sel = index == kprim
        if not sel.any():
            continue
        ps = tuple(c[sel] for c in p)
        nk = prim.normal(ps)
        for i in range(3):
            n[i][sel] = nk[i]
        lk = prim.local(ps)
        ak = prim.material.albedo(*lk)
        for i in range(3):
            albedo[i][sel] = ak[i]
        specular[sel] = prim.material.specular
        reflective[sel] = prim.material.reflective_holes
    # Normals face the camera (planes are two-sided).
    facing = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
    flip = np.where(facing > 0, -1.0, 1.0)
    n = [c * flip for c in n]

    light = _normalize(spec.light_direction)
    lambert = np.maximum(n[0] * light[0] + n[1] * light[1] + n[2] * light[2], 0.0)
    origin = tuple(p[i] + _SHADOW_OFFSET * n[i] for i in range(3))
    lit_candidates = hit & (lambert > 0)
    shadow = np.ones(h * w, bool)
    if lit_candidates.any():
        sub_o = tuple(c[lit_candidates] for c in origin)
        shadow[lit_candidates] = _any_hit(primitives, sub_o, light)
    lit = np.where(shadow, 0.0, 1.0)

    # Blinn-Phong highlight: half vector between the light and the view direction.
    inv_len = 1.0 / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    hv = [light[i] - d[i] * inv_len for i in range(3)]
    hv_len = np.sqrt(hv[0] * hv[0] + hv[1] * hv[1] + hv[2] * hv[2])
    n_dot_h = np.maximum((n[0] * hv[0] + n[1] * hv[1] + n[2] * hv[2]) / hv_len, 0.0)
    highlight = n_dot_h
    for _ in range(5):  # (n.h)^32 by repeated squaring (exact, no pow)
        highlight = highlight * highlight

    shade = spec.ambient + (1.0 - spec.ambient) * lambert * lit
    rgb = np.empty((h * w, 3), np.float64)
    for i in range(3):
        linear = albedo[i] * albedo[i] * shade + specular * highlight * lit
        rgb[:, i] = np.sqrt(np.clip(linear, 0.0, 1.0))
    rgb[~hit] = 0.0
    rgb8 = np.floor(rgb * 255.0 + 0.5)
    if spec.rgb_noise:
        jitter = np.floor(rng.random((h * w, 3)) * (2 * spec.rgb_noise + 1)) - spec.rgb_noise
        rgb8 = rgb8 + jitter
    rgb8 = np.clip(rgb8, 0, 255).astype(np.uint8).reshape(h, w, 3)

    z = np.where(hit, t, 0.0)
    depth = z.copy()
    if spec.sensor == "structured_light":
        depth = _structured_light(spec, rng, primitives, z, hit, origin, right, reflective, highlight,
                                  p, index)
    elif spec.sensor != "clean":
        raise ValueError(f"sensor: expected 'clean' or 'structured_light', got {spec.sensor!r}")
    depth16 = np.clip(np.floor(depth + 0.5), 0, 65535).astype(np.uint16).reshape(h, w)
    labels = relabel_consecutive(labels.reshape(h, w))
    return {"rgb": rgb8, "depth": depth16, "labels": labels, "depth_clean": z.reshape(h, w)}


def _structured_light(spec, rng, primitives, z, hit, origin, right, reflective, highlight, p, index):
    """A Kinect / Xtion-like depth sensor on top of the exact depth ``z`` (mm).

    * projector shadow: points the projector (75 mm to the right of the camera) cannot see
      get no depth, which leaves holes beside the right-hand edges of objects;
    * disparity d = f b / z with Gaussian noise (0.08 px) quantised to 1/8 px, so depth noise
      grows with z^2 (about 3 mm at 1 m);
    * dropouts: half of the pixels at depth discontinuities, 0.2 % speckle, and highlights /
      patches on reflective materials ("reflections from the surface of a bag", Sec. IV-E);
    * range: 450 mm to 4 m, and no depth in a thin band at the left, right and bottom
      borders (as in registered Kinect / Xtion frames).
    """
    h, w = spec.height, spec.width
    fx = spec.intrinsics.fx
    baseline = 75.0
    projector = tuple(spec.camera_position[i] + baseline * right[i] for i in range(3))
    valid = hit.copy()
    sel = np.flatnonzero(hit)
    sub_o = tuple(c[sel] for c in origin)
    to_proj = tuple(projector[i] - sub_o[i] for i in range(3))
    valid[sel] &= ~_any_hit(primitives, sub_o, to_proj, t_max=1.0)

    disparity = np.where(valid, fx * baseline / np.where(valid, z, 1.0), 0.0)
    disparity = disparity + 0.08 * rng.normal(h * w)
    quantised = np.floor(disparity * 8.0 + 0.5) / 8.0
    depth = np.where(valid & (quantised > 0), fx * baseline / np.where(quantised > 0, quantised, 1.0), 0.0)

    zz = z.reshape(h, w)
    edge = np.zeros((h, w), bool)
    threshold = np.maximum(20.0, 0.03 * zz)
    dv = np.abs(zz[1:, :] - zz[:-1, :]) > np.minimum(threshold[1:, :], threshold[:-1, :])
    dh = np.abs(zz[:, 1:] - zz[:, :-1]) > np.minimum(threshold[:, 1:], threshold[:, :-1])
    edge[1:, :] |= dv
    edge[:-1, :] |= dv
    edge[:, 1:] |= dh
    edge[:, :-1] |= dh
    drop = (edge.ravel() & (rng.random(h * w) < 0.5)) | (rng.random(h * w) < 0.002)
    if reflective.any():
        patches = np.zeros(h * w)
        rsel = np.flatnonzero(reflective)
        patches[rsel] = value_noise(p[0][rsel], p[1][rsel], p[2][rsel], 25.0, spec.seed + 99)
        drop |= reflective & ((highlight > 0.2) | (patches > 0.68))
    depth = np.where(drop, 0.0, depth)
    depth = np.where((depth < 450.0) | (depth > 4000.0), 0.0, depth).reshape(h, w)
    # Registration border: the depth-to-colour warp leaves no depth in a few edge columns / rows.
    border = max(1, w // 80)
    depth[:, :border] = 0.0
    depth[:, w - max(1, border // 2):] = 0.0
    depth[h - max(1, border // 2):, :] = 0.0
    return depth.ravel()


# --------------------------------------------------------------------------------------------
# Recipes
# --------------------------------------------------------------------------------------------

PALETTE = [
    (0.82, 0.16, 0.13), (0.12, 0.36, 0.78), (0.96, 0.78, 0.12), (0.16, 0.62, 0.27),
    (0.93, 0.47, 0.10), (0.56, 0.22, 0.68), (0.10, 0.66, 0.72), (0.90, 0.90, 0.86),
    (0.28, 0.28, 0.32), (0.80, 0.36, 0.58), (0.50, 0.34, 0.22), (0.62, 0.78, 0.20),
    (0.95, 0.60, 0.60), (0.40, 0.55, 0.90),
]
TEXTURES = ("plain", "stripes", "checker", "noise")


class _Materials:
    """Distinct object materials drawn from the palette in a seeded order."""

    def __init__(self, rng: _Rand):
        self.rng = rng
        self.order = rng.permutation(len(PALETTE))
        self.next = 0

    def object(self, texture: str | None = None, **overrides) -> Material:
        base = PALETTE[self.order[self.next % len(PALETTE)]]
        self.next += 1
        jitter = self.rng.uniform(0.9, 1.05)
        color = tuple(min(1.0, c * jitter) for c in base)
        texture = texture or TEXTURES[self.rng.integer(0, len(TEXTURES))]
        second = PALETTE[self.order[(self.next + 5) % len(PALETTE)]]
        params = dict(color=color, texture=texture, color2=second if texture in ("stripes", "checker") else None,
                      scale=self.rng.uniform(8.0, 22.0), axis=self.rng.integer(0, 3),
                      amount=1.0 if texture in ("stripes", "checker") else 0.8, seed=self.rng.integer(0, 1 << 30))
        params.update(overrides)
        return Material(**params)


def _wood(seed: int, color=(0.62, 0.45, 0.30), color2=(0.45, 0.30, 0.19)) -> Material:
    return Material(color=color, color2=color2, texture="wood", scale=18.0, axis=0, amount=1.0, seed=seed)


def _room(rng: _Rand, floor_z: float, wall_y: float) -> list[SceneObject]:
    floor = Plane((0.0, 0.0, floor_z), (0.0, 0.0, 1.0),
                  Material((0.55, 0.55, 0.58), (0.42, 0.42, 0.46), "noise", 30.0, seed=rng.integer(0, 1 << 30)))
    wall = Plane((0.0, wall_y, 0.0), (0.0, -1.0, 0.0),
                 Material((0.86, 0.84, 0.78), (0.78, 0.76, 0.70), "noise", 80.0, amount=0.6,
                          seed=rng.integer(0, 1 << 30)))
    return [SceneObject([floor], 0, "floor"), SceneObject([wall], 0, "wall")]


def _table(rng: _Rand, center=(0.0, 100.0), half=(650.0, 450.0)) -> SceneObject:
    top = Box((center[0], center[1], -20.0), (half[0], half[1], 20.0), _wood(rng.integer(0, 1 << 30)))
    return SceneObject([top], 0, "table")


def _along(base, yaw: float, dx: float, dy: float = 0.0):
    """The point ``base`` + dx along the yaw frame's x axis + dy along its y axis (xy only)."""
    cs, sn = _cos_sin_deg(yaw)
    return (base[0] + cs * dx - sn * dy, base[1] + sn * dx + cs * dy)


def recipe_tabletop_stacked(seed: int) -> SceneSpec:
    """Boxes, cylinders and spheres on a table; one box stacked on another, objects touching."""
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=10.0: rng.uniform(-s, s)  # noqa: E731 - small seeded jitter
    objects = _room(rng, -760.0, 1400.0) + [_table(rng)]
    yaw_a = 15.0 + j(8.0)
    a_center = (-190.0 + j(), 40.0 + j())
    a_half = (70.0, 45.0, 55.0)
    objects.append(SceneObject([Box((*a_center, 55.0), a_half, mats.object(), yaw_a)], 1, "box (bottom of stack)"))
    b_center = _along(a_center, yaw_a, j(12.0), j(6.0))
    objects.append(SceneObject([Box((*b_center, 110.0 + 30.0), (48.0, 34.0, 30.0), mats.object(), yaw_a + 25.0 + j(8.0))],
                               2, "box stacked on box 1"))
    c_xy = _along(a_center, yaw_a, a_half[0] + 35.0, j(15.0))  # touches the +x face of box 1
    objects.append(SceneObject([Cylinder((*c_xy, 60.0), 35.0, 60.0, mats.object("stripes"))], 3,
                               "can touching box 1"))
    objects.append(SceneObject([Sphere((60.0 + j(), -80.0 + j(), 45.0), 45.0, mats.object())], 4, "ball"))
    yaw_e = -20.0 + j(10.0)
    e_center = (230.0 + j(), 120.0 + j())
    cs, sn = _cos_sin_deg(yaw_e)
    objects.append(SceneObject([Cylinder((*e_center, 30.0), 30.0, 80.0, mats.object(), axis=(cs, sn, 0.0))], 5,
                               "can lying on its side"))
    # Sphere of radius 32 resting on the table and touching the lying cylinder (radius 30).
    reach = math.sqrt(62.0 * 62.0 - 2.0 * 2.0)  # centre distance 30 + 32, height difference 2
    f_xy = _along(e_center, yaw_e, 20.0 + j(15.0), -reach)
    objects.append(SceneObject([Sphere((*f_xy, 32.0), 32.0, mats.object())], 6, "ball touching the lying can"))
    objects.append(SceneObject([Box((20.0 + j(), 190.0 + j(), 20.0), (80.0, 55.0, 20.0), mats.object(),
                                    5.0 + j(15.0))], 7, "flat box"))
    objects.append(SceneObject([Cylinder((-40.0 + j(), -170.0 + j(), 50.0), 40.0, 50.0, mats.object())], 8, "mug"))
    return SceneSpec("tabletop_stacked", "tabletop_stacked", seed, (0.0, -600.0, 560.0), (0.0, 30.0, 30.0),
                     objects, description="8 objects on a wooden table: a box stacked on a box, a can touching "
                     "a box, a ball touching a lying can",
                     exercises=["Algorithm 1 union masks (stack, touching pairs)", "occlusion",
                                "Sec. IV-E stacked / touching failure cases"])


def recipe_cabinet_two_levels(seed: int) -> SceneSpec:
    """A cabinet with objects on two shelves and an open drawer (HIOD-like hierarchy)."""
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=10.0: rng.uniform(-s, s)  # noqa: E731
    objects = _room(rng, 0.0, 420.0)
    cab = Material((0.93, 0.91, 0.86), (0.84, 0.82, 0.76), "noise", 40.0, amount=0.5, seed=rng.integer(0, 1 << 30))
    panels = [
        Box((-391.0, 200.0, 500.0), (9.0, 200.0, 500.0), cab), Box((391.0, 200.0, 500.0), (9.0, 200.0, 500.0), cab),
        Box((0.0, 391.0, 500.0), (382.0, 9.0, 500.0), cab), Box((0.0, 200.0, 991.0), (400.0, 200.0, 9.0), cab),
        Box((0.0, 200.0, 20.0), (382.0, 200.0, 20.0), cab),
        Box((0.0, 200.0, 291.0), (382.0, 191.0, 9.0), cab),   # lower shelf, top at z = 300
        Box((0.0, 200.0, 631.0), (382.0, 191.0, 9.0), cab),   # upper shelf, top at z = 640
    ]
    objects.append(SceneObject(panels, 0, "cabinet"))
    drawer_mat = _wood(rng.integer(0, 1 << 30), (0.70, 0.55, 0.38), (0.55, 0.40, 0.26))
    handle = Material((0.25, 0.25, 0.27), specular=0.4)
    drawer = [
        Box((0.0, -40.0, 56.0), (360.0, 280.0, 6.0), drawer_mat),         # bottom (y -320..240), top at z = 62
        Box((0.0, -311.0, 125.0), (380.0, 9.0, 85.0), drawer_mat),        # front panel, z 40..210
        Box((-351.0, -40.0, 126.0), (9.0, 280.0, 64.0), drawer_mat),      # side walls, z 62..190
        Box((351.0, -40.0, 126.0), (9.0, 280.0, 64.0), drawer_mat),
        Box((0.0, 231.0, 126.0), (342.0, 9.0, 64.0), drawer_mat),
        Box((0.0, -326.0, 170.0), (70.0, 6.0, 9.0), handle),
    ]
    objects.append(SceneObject(drawer, 0, "drawer"))
    # In the open drawer (its floor is at z = 62).
    objects.append(SceneObject([Box((-150.0 + j(), -170.0 + j(), 62.0 + 55.0), (60.0, 40.0, 55.0), mats.object(),
                                    10.0 + j(10.0))], 1, "box in the drawer"))
    objects.append(SceneObject([Sphere((130.0 + j(), -160.0 + j(), 62.0 + 48.0), 48.0, mats.object())], 2,
                               "ball in the drawer"))
    # Lower shelf (z = 300): a bottle touching a box, and a ball.
    bottle_x = -210.0 + j()
    objects.append(SceneObject([Cylinder((bottle_x, 170.0, 300.0 + 110.0), 35.0, 110.0, mats.object("stripes"))],
                               3, "bottle"))
    objects.append(SceneObject([Box((bottle_x + 35.0 + 70.0, 170.0 + j(8.0), 300.0 + 80.0), (70.0, 50.0, 80.0),
                                    mats.object())], 4, "box touching the bottle"))
    objects.append(SceneObject([Sphere((210.0 + j(), 150.0 + j(), 300.0 + 50.0), 50.0, mats.object())], 5, "ball"))
    # Upper shelf (z = 640): a box stacked on a box, and a can.
    base = (-120.0 + j(), 200.0 + j())
    objects.append(SceneObject([Box((*base, 640.0 + 60.0), (90.0, 60.0, 60.0), mats.object(), j(6.0))], 6,
                               "box (bottom of stack)"))
    objects.append(SceneObject([Box((base[0] + j(15.0), base[1] + j(8.0), 760.0 + 35.0), (60.0, 45.0, 35.0),
                                    mats.object(), 15.0 + j(10.0))], 7, "box stacked on box 6"))
    objects.append(SceneObject([Cylinder((190.0 + j(), 170.0 + j(), 640.0 + 70.0), 40.0, 70.0, mats.object())], 8,
                               "can"))
    return SceneSpec("cabinet_two_levels", "cabinet_two_levels", seed, (60.0, -1100.0, 1250.0), (0.0, 120.0, 430.0),
                     objects, light_direction=(-0.3, -1.0, 0.9), ambient=0.35,
                     description="8 objects in a cabinet: two shelves and an open drawer below (support surfaces "
                     "at three heights)",
                     exercises=["hierarchical multi-plane scene (HIOD)", "objects inside a drawer",
                                "stacked objects inside furniture"])


def recipe_tabletop_structured_light(seed: int) -> SceneSpec:
    """A tabletop seen through a simulated structured-light depth camera (noise and holes)."""
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=10.0: rng.uniform(-s, s)  # noqa: E731
    objects = _room(rng, -760.0, 1400.0) + [_table(rng)]
    bag = Material((0.20, 0.22, 0.30), (0.35, 0.38, 0.50), "noise", 30.0, amount=0.6, seed=rng.integer(0, 1 << 30),
                   specular=0.8, reflective_holes=True)
    objects.append(SceneObject([Ellipsoid((-160.0 + j(), 60.0 + j(), 60.0), (110.0, 70.0, 60.0), bag, 20.0 + j(10.0))],
                               1, "shiny bag (depth drops out on its highlights)"))
    objects.append(SceneObject([Box((60.0 + j(), 170.0 + j(), 140.0), (95.0, 35.0, 140.0), mats.object("stripes"),
                                    -10.0 + j(6.0))], 2, "tall cereal box (projector shadow beside it)"))
    objects.append(SceneObject([Cylinder((160.0 + j(), -40.0 + j(), 60.0), 33.0, 60.0, mats.object())], 3, "can"))
    objects.append(SceneObject([Sphere((-10.0 + j(), -130.0 + j(), 40.0), 40.0, mats.object())], 4, "ball"))
    objects.append(SceneObject([Box((250.0 + j(), 90.0 + j(), 25.0), (40.0, 30.0, 25.0), mats.object(), j(30.0))], 5,
                               "small box"))
    cs, sn = _cos_sin_deg(60.0 + j(10.0))
    objects.append(SceneObject([Cylinder((-250.0 + j(), -140.0 + j(), 25.0), 25.0, 90.0, mats.object(),
                                         axis=(cs, sn, 0.0))], 6, "lying tube"))
    return SceneSpec("tabletop_structured_light", "tabletop_structured_light", seed, (-80.0, -650.0, 600.0),
                     (0.0, 60.0, 30.0), objects, sensor="structured_light",
                     description="6 objects on a table, depth from a simulated structured-light camera: projector "
                     "shadows, z^2 noise, disparity steps, edge dropouts, holes on a shiny bag",
                     exercises=["depth noise and holes at object edges", "reflective surface (Sec. IV-E row 3)",
                                "noise masks from the depth image in stage 1"])


def recipe_flat_and_thin(seed: int) -> SceneSpec:
    """Flat and thin objects: a pen, a card, a book, two cereal boxes stacked flat, a keyboard."""
    rng = _Rand(seed)
    mats = _Materials(rng)
    j = lambda s=8.0: rng.uniform(-s, s)  # noqa: E731
    table = _table(rng)
    objects = _room(rng, -760.0, 1400.0) + [table]
    cs, sn = _cos_sin_deg(25.0 + j(10.0))
    objects.append(SceneObject([Cylinder((-120.0 + j(), -130.0 + j(), 5.0), 5.0, 70.0,
                                         Material((0.10, 0.18, 0.55), specular=0.3), axis=(cs, sn, 0.0))], 1,
                               "pen (radius 5 mm)"))
    objects.append(SceneObject([Box((-140.0 + j(), 140.0 + j(), 12.0), (105.0, 75.0, 12.0), mats.object("stripes"),
                                    -8.0 + j(4.0))], 2, "book lying flat (24 mm)"))
    objects.append(SceneObject([Box((90.0 + j(), -110.0 + j(), 1.0), (43.0, 27.0, 1.0), Material((0.95, 0.95, 0.93)),
                                    30.0 + j(10.0))], 3, "card (2 mm thick)"))
    yaw = 5.0 + j(3.0)
    base = (170.0 + j(), 165.0 + j())
    objects.append(SceneObject([Box((*base, 30.0), (150.0, 100.0, 30.0), mats.object(), yaw)], 4,
                               "cereal box lying flat"))
    objects.append(SceneObject([Box((*base, 90.0), (150.0, 100.0, 30.0), mats.object(), yaw)], 5,
                               "identical cereal box stacked exactly on top (one flat surface in depth)"))
    objects.append(SceneObject([Box((-330.0 + j(), 150.0 + j(), 15.0), (220.0, 70.0, 15.0),
                                    Material((0.22, 0.22, 0.24), (0.55, 0.55, 0.58), "checker", 18.0), 85.0 + j(3.0))],
                               6, "keyboard pointing away from the camera (depth varies along it)"))
    objects.append(SceneObject([Box((-40.0 + j(), -20.0 + j(), 20.0), (60.0, 60.0, 20.0), table.primitives[0].material,
                                    j(20.0))], 7, "box with the table's own wood texture (depth-only cue)"))
    return SceneSpec("flat_and_thin", "flat_and_thin", seed, (0.0, -560.0, 680.0), (-20.0, 90.0, 0.0), objects,
                     description="7 flat or thin objects: pen, card, book, two cereal boxes stacked flat, keyboard, "
                     "a table-coloured box",
                     exercises=["thin and flat objects (Sec. IV-E rows 2 and 4)", "RGB-only cues (card, stacked boxes)",
                                "depth-only cue (table-coloured box)", "elongated object"])


def recipe_floor_clutter(seed: int, n_objects: int = 12) -> SceneSpec:
    """Small objects on the floor placed at random from the seed (OCID-like), some touching."""
    rng = _Rand(seed)
    mats = _Materials(rng)
    objects = _room(rng, 0.0, 2500.0)
    placed: list[tuple[float, float, float]] = []  # (x, y, footprint radius)
    label = 0
    attempts = 0
    while label < n_objects and attempts < 2000:
        attempts += 1
        kind = ("box", "cylinder", "sphere", "lying")[rng.integer(0, 4)]
        if kind == "box":
            half = (rng.uniform(25.0, 65.0), rng.uniform(20.0, 45.0), rng.uniform(15.0, 60.0))
            radius = math.sqrt(half[0] * half[0] + half[1] * half[1])
        elif kind == "cylinder":
            cyl_r, cyl_h = rng.uniform(20.0, 40.0), rng.uniform(25.0, 70.0)
            radius = cyl_r
        elif kind == "sphere":
            radius = rng.uniform(22.0, 45.0)
        else:
            cyl_r, cyl_h = rng.uniform(12.0, 25.0), rng.uniform(40.0, 80.0)
            radius = math.sqrt(cyl_h * cyl_h + cyl_r * cyl_r)
        if placed and rng.random() < 0.35:
            # Touch a previous object: bounding circles tangent (real contact for balls and cans).
            px, py, pr = placed[rng.integer(0, len(placed))]
            c, s = _cos_sin_deg(rng.uniform(-180.0, 180.0))
            x, y = px + (pr + radius) * c, py + (pr + radius) * s
        else:
            x, y = rng.uniform(-330.0, 330.0), rng.uniform(-200.0, 260.0)
        if abs(x) > 360.0 or y < -230.0 or y > 300.0:
            continue
        if any((x - qx) * (x - qx) + (y - qy) * (y - qy) < (radius + qr) * (radius + qr) - 1e-6
               for qx, qy, qr in placed):
            continue
        label += 1
        mat = mats.object()
        yaw = rng.uniform(-90.0, 90.0)
        if kind == "box":
            prim = Box((x, y, half[2]), half, mat, yaw)
        elif kind == "cylinder":
            prim = Cylinder((x, y, cyl_h), cyl_r, cyl_h, mat)
        elif kind == "sphere":
            prim = Sphere((x, y, radius), radius, mat)
        else:
            c, s = _cos_sin_deg(yaw)
            prim = Cylinder((x, y, cyl_r), cyl_r, cyl_h, mat, axis=(c, s, 0.0))
        objects.append(SceneObject([prim], label, kind))
        placed.append((x, y, radius))
    return SceneSpec("floor_clutter", "floor_clutter", seed, (0.0, -480.0, 700.0), (0.0, 40.0, 0.0), objects,
                     light_direction=(0.3, -0.5, 1.0),
                     description=f"{label} small objects on the floor at seeded random places, some touching",
                     exercises=["dense clutter (OCID-like)", "many small objects (attention spread, Sec. IV-C)"])


RECIPES = {
    "tabletop_stacked": recipe_tabletop_stacked,
    "cabinet_two_levels": recipe_cabinet_two_levels,
    "tabletop_structured_light": recipe_tabletop_structured_light,
    "flat_and_thin": recipe_flat_and_thin,
    "floor_clutter": recipe_floor_clutter,
}

#: The scenes committed under ``data/``: name -> (recipe, seed).
BUNDLED = {
    "tabletop_stacked": ("tabletop_stacked", 1),
    "cabinet_two_levels": ("cabinet_two_levels", 2),
    "tabletop_structured_light": ("tabletop_structured_light", 3),
    "flat_and_thin": ("flat_and_thin", 4),
    "floor_clutter": ("floor_clutter", 5),
}


def make_spec(recipe: str, seed: int, size: tuple[int, int] | None = None, **kwargs) -> SceneSpec:
    """The :class:`SceneSpec` of ``recipe`` for ``seed``; ``size`` = (width, height) rescales the
    camera (intrinsics scale with it, so the view is the same at a lower resolution)."""
    if recipe not in RECIPES:
        raise ValueError(f"recipe: expected one of {sorted(RECIPES)}, got {recipe!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {seed!r}")
    spec = RECIPES[recipe](int(seed), **kwargs)
    if size is not None:
        width, height = (int(s) for s in size)
        if width < 8 or height < 8:
            raise ValueError(f"size: expected (width, height) of at least 8 pixels, got {size!r}")
        spec.width, spec.height = width, height
    return spec


def generate_scene(recipe: str, seed: int = 0, size: tuple[int, int] | None = None, name: str | None = None,
                   **kwargs) -> Scene:
    """Render one synthetic scene as a :class:`Scene` (exact labels, known intrinsics).

    recipe: one of ``RECIPES`` (see the module docstring); seed: integer >= 0; size:
    optional (width, height), default 640x480 (use e.g. (160, 120) for fast tests).
    Extra keyword arguments go to the recipe (``floor_clutter`` takes ``n_objects``).
    """
    spec = make_spec(recipe, seed, size, **kwargs)
    out = render(spec)
    return Scene(rgb=out["rgb"], depth=out["depth"].astype(np.float32), labels=out["labels"],
                 intrinsics=spec.intrinsics, name=name or spec.name,
                 source=SceneSource("synthetic", f"{recipe}?seed={seed}&v={GENERATOR_VERSION}"))


# --------------------------------------------------------------------------------------------
# Bundled scenes: regenerate / check
# --------------------------------------------------------------------------------------------

def _default_data_dir() -> Path:
    return Path(__file__).resolve().parents[2] / "data"


def array_digest(array: np.ndarray) -> str:
    """sha256 of an array's values (little-endian, C order), independent of the PNG encoder."""
    array = np.ascontiguousarray(array)
    little = array.astype(array.dtype.newbyteorder("<"), copy=False)
    return hashlib.sha256(little.tobytes()).hexdigest()


def bundled_arrays(name: str) -> dict[str, np.ndarray]:
    """The exact arrays of bundled scene ``name`` as written to ``data/`` (rgb, depth uint16, label uint8)."""
    if name not in BUNDLED:
        raise ValueError(f"name: expected one of {sorted(BUNDLED)}, got {name!r}")
    recipe, seed = BUNDLED[name]
    out = render(make_spec(recipe, seed))
    return {"rgb": out["rgb"], "depth": out["depth"], "label": out["labels"].astype(np.uint8)}


def regenerate_bundled(out_dir=None, names=None, verbose: bool = False) -> dict:
    """Render the bundled scenes and write ``<name>_{rgb,depth,label}.png`` and ``scenes.json``.

    out_dir: target folder (default: the repository's ``data/``). names: subset of
    ``BUNDLED`` (default all). Returns the manifest (also written as ``scenes.json``),
    with seeds, generator version, object counts and array digests (sha256 of the pixel
    values, so they do not depend on the PNG encoder; the file sizes do).
    """
    out_dir = Path(out_dir) if out_dir is not None else _default_data_dir()
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(BUNDLED) if names is None else list(names)
    entries = []
    for name in names:
        recipe, seed = BUNDLED[name]
        start = time.perf_counter()
        spec = make_spec(recipe, seed)
        arrays = bundled_arrays(name)
        seconds = time.perf_counter() - start
        scene = Scene(rgb=arrays["rgb"], depth=arrays["depth"].astype(np.float32), labels=arrays["label"],
                      intrinsics=spec.intrinsics, name=name)
        paths = save_scene(scene, out_dir, name)
        entry = {
            "name": name, "recipe": recipe, "seed": seed, "width": spec.width, "height": spec.height,
            "num_objects": scene.num_objects, "designed_objects": spec.designed_objects,
            "description": spec.description, "exercises": spec.exercises, "sensor": spec.sensor,
            "holes_percent": round(100.0 * float(np.mean(arrays["depth"] == 0)), 2),
            "files": {key: path.name for key, path in paths.items()},
            "bytes": {key: path.stat().st_size for key, path in paths.items()},
            "sha256": {key: array_digest(arrays[key]) for key in ("rgb", "depth", "label")},
        }
        entries.append(entry)
        if verbose:
            total = sum(entry["bytes"].values()) / 1024
            print(f"{name:28s} seed {seed}: {scene.num_objects:2d} objects, {total:7.1f} KiB, {seconds:5.2f} s")
    manifest_path = out_dir / "scenes.json"
    previous = {}
    if manifest_path.is_file() and set(names) != set(BUNDLED):
        previous = {e["name"]: e for e in json.loads(manifest_path.read_text()).get("scenes", [])}
    merged = {**previous, **{e["name"]: e for e in entries}}
    manifest = {
        "generator": "zisvfm_lite.scenes.synthetic", "generator_version": GENERATOR_VERSION,
        "regenerate": "python -m zisvfm_lite.scenes.synthetic --regenerate",
        "camera": {"fx": FX, "fy": FY, "cx": CX, "cy": CY, "width": WIDTH, "height": HEIGHT},
        "conventions": {"depth": "uint16 millimetres, 0 = hole", "label": "uint8, 0 = not an object, 1..K objects",
                        "rgb": "8-bit RGB"},
        "scenes": [merged[n] for n in BUNDLED if n in merged],
    }
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def check_bundled(data_dir=None, names=None) -> list[str]:
    """Regenerate bundled scenes in memory and compare with the PNGs in ``data_dir``.

    Returns a list of problems (empty when every array matches bit for bit).
    """
    from .scene import read_depth, read_label, read_rgb

    data_dir = Path(data_dir) if data_dir is not None else _default_data_dir()
    problems = []
    for name in (list(BUNDLED) if names is None else names):
        arrays = bundled_arrays(name)
        stored = {"rgb": read_rgb(data_dir / f"{name}_rgb.png"),
                  "depth": read_depth(data_dir / f"{name}_depth.png").astype(np.uint16),
                  "label": read_label(data_dir / f"{name}_label.png").astype(np.uint8)}
        for key in ("rgb", "depth", "label"):
            if stored[key].shape != arrays[key].shape or not np.array_equal(stored[key], arrays[key]):
                differing = (int(np.sum(np.any(stored[key] != arrays[key], axis=-1) if key == "rgb"
                                        else stored[key] != arrays[key]))
                             if stored[key].shape == arrays[key].shape else "shape")
                problems.append(f"{name}: {key} differs from the regenerated array ({differing} pixels)")
    return problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m zisvfm_lite.scenes.synthetic",
                                     description="Render the seeded synthetic RGB-D scenes with exact labels.")
    parser.add_argument("--regenerate", action="store_true", help="rewrite the bundled scenes (default: data/)")
    parser.add_argument("--check", action="store_true", help="regenerate in memory and compare with data/")
    parser.add_argument("--out", type=Path, default=None, help="output folder")
    parser.add_argument("--recipe", choices=sorted(RECIPES), help="render one recipe instead")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), default=None)
    args = parser.parse_args(argv)
    if args.recipe:
        start = time.perf_counter()
        scene = generate_scene(args.recipe, args.seed, args.size, name=f"{args.recipe}_{args.seed}")
        out = args.out or Path(".")
        save_scene(scene, out)
        print(f"{scene!r} written to {out} in {time.perf_counter() - start:.2f} s")
        return 0
    if args.check:
        problems = check_bundled(args.out)
        print("\n".join(problems) if problems else "all bundled scenes regenerate bit for bit")
        return 1 if problems else 0
    if args.regenerate:
        start = time.perf_counter()
        regenerate_bundled(args.out, verbose=True)
        print(f"done in {time.perf_counter() - start:.1f} s")
        return 0
    parser.print_help()
    return 2


if __name__ == "__main__":
    sys.exit(main())
