"""Platform-independent maths and seeded random numbers, materials, analytic primitives (plane,
box, cylinder, ellipsoid, sphere) and the scene specification of the synthetic generator.

Every number the maths and the random numbers give is bit-for-bit the same on every machine
(see the package docstring)."""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ...constants import DEFAULT_CX, DEFAULT_CY, DEFAULT_FX, DEFAULT_FY
from ...camera import Intrinsics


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
        return low + (high - low) * self.random(size)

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
    """Smooth 3-D value noise in [0, 1): hashed lattice values, trilinear with smoothstep weights.

    Parameters
    ----------
    x, y, z : numpy.ndarray
        Coordinates (mm).
    cell : float
        Lattice spacing (mm).
    seed : int
        Hash seed.

    Returns
    -------
    numpy.ndarray
        Noise values in [0, 1), shaped like ``x``.
    """
    gx, gy, gz = x / cell, y / cell, z / cell
    fx0, fy0, fz0 = np.floor(gx), np.floor(gy), np.floor(gz)
    ix, iy, iz = fx0.astype(np.int64), fy0.astype(np.int64), fz0.astype(np.int64)
    tx, ty, tz = gx - fx0, gy - fy0, gz - fz0
    tx, ty, tz = tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty), tz * tz * (3.0 - 2.0 * tz)
    out = np.zeros_like(gx)
    for dx, dy, dz in itertools.product((0, 1), repeat=3):
        weight = (tx if dx else 1.0 - tx) * (ty if dy else 1.0 - ty) * (tz if dz else 1.0 - tz)
        out = out + weight * _hash_noise(ix + dx, iy + dy, iz + dz, seed)
    return out



WIDTH, HEIGHT = 640, 480
# The synthetic camera is the kit's default camera (zisvfm_lite.constants), at 640 x 480.
FX, FY, CX, CY = DEFAULT_FX, DEFAULT_FY, DEFAULT_CX, DEFAULT_CY
_EPS = 1e-6          # minimum ray parameter counted as a hit (millimetres along a unit-z ray)
_SHADOW_OFFSET = 0.5  # mm, shadow and projector rays start this far off the surface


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
        """The surface colour at local coordinates: ``color`` blended towards ``color2`` by the texture.

        Parameters
        ----------
        lx, ly, lz : numpy.ndarray
            Local (texture) coordinates, mm.

        Returns
        -------
        tuple of 3 arrays
            Red, green and blue albedo in [0, 1].
        """
        c1 = np.asarray(self.color, np.float64)
        c2 = np.asarray(self.color2 if self.color2 is not None else tuple(0.55 * c for c in self.color))
        coords = (lx, ly, lz)
        if self.texture == "plain":
            w = np.zeros_like(lx)
        elif self.texture == "stripes":
            w = (np.floor(coords[self.axis] / self.scale).astype(np.int64) & 1).astype(np.float64)
        elif self.texture == "checker":
            cells = sum(np.floor(c / self.scale).astype(np.int64) for c in coords)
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
        return tuple(c1[i] + (c2[i] - c1[i]) * (w * self.amount) for i in range(3))


def _basis(w, alt) -> tuple[tuple, tuple]:
    """Unit vectors u, v completing the unit ``w`` to a right-handed frame (``alt`` is the
    reference axis where ``w`` is close to x)."""
    u = _normalize(_cross(w, (1.0, 0.0, 0.0) if abs(w[0]) < 0.9 else alt))
    return u, _cross(w, u)


def _coords(p, origin, axes) -> tuple:
    """The points ``p`` in the frame at ``origin`` spanned by the unit ``axes``."""
    w = (p[0] - origin[0], p[1] - origin[1], p[2] - origin[2])
    return tuple(w[0] * e[0] + w[1] * e[1] + w[2] * e[2] for e in axes)


class Plane:
    """Infinite plane through ``point`` with unit ``normal``."""

    def __init__(self, point, normal, material: Material):
        self.point, self.n, self.material = tuple(map(float, point)), _normalize(normal), material
        self.u, self.v = _basis(self.n, (0.0, 1.0, 0.0))

    def intersect(self, o, d):
        """Closed-form ray-plane intersection.

        Parameters
        ----------
        o : tuple of 3 arrays
            Ray origins (x, y, z), mm.
        d : tuple of 3 arrays
            Ray directions (unit vectors).

        Returns
        -------
        numpy.ndarray
            Ray parameter t of the nearest hit in front of the origin, ``inf`` where the ray misses.
        """
        n, p = self.n, self.point
        denom = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
        num = n[0] * (p[0] - o[0]) + n[1] * (p[1] - o[1]) + n[2] * (p[2] - o[2])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        return np.where(np.isfinite(t) & (t > _EPS), t, np.inf)

    def normal(self, p):
        """The plane's normal at every point.

        Parameters
        ----------
        p : tuple of 3 arrays
            Points (x, y, z) on the surface, mm.

        Returns
        -------
        tuple of 3 arrays
            The unit outward normal at every point.
        """
        return tuple(np.full(np.shape(p[0]), c) for c in self.n)

    def local(self, p):
        """Coordinates in the plane's (u, v, n) frame.

        Parameters
        ----------
        p : tuple of 3 arrays
            Points (x, y, z) on the surface, mm.

        Returns
        -------
        tuple of 3 arrays
            The points in the primitive's own frame (texture coordinates), mm.
        """
        return _coords(p, self.point, (self.u, self.v, self.n))


class _YawFrame:
    """A frame rotated by ``yaw`` degrees about the world z axis, centred at ``center``."""

    def __init__(self, center, yaw: float):
        self.center = tuple(map(float, center))
        self.cs, self.sn = _cos_sin_deg(yaw)

    def local(self, p):
        px, py, pz = p[0] - self.center[0], p[1] - self.center[1], p[2] - self.center[2]
        return (self.cs * px + self.sn * py, -self.sn * px + self.cs * py, pz)

    def to_local_dir(self, d):
        return (self.cs * d[0] + self.sn * d[1], -self.sn * d[0] + self.cs * d[1], d[2])

    def to_world_dir(self, v):
        return (self.cs * v[0] - self.sn * v[1], self.sn * v[0] + self.cs * v[1], v[2])



class Box(_YawFrame):
    """Box with half sizes ``half`` (x, y, z), rotated by ``yaw`` degrees about z."""

    def __init__(self, center, half, material: Material, yaw: float = 0.0):
        super().__init__(center, yaw)
        self.half, self.material = tuple(map(float, half)), material
        self.bound = (self.center, math.sqrt(sum(h * h for h in self.half)) * 1.001 + 1.0)  # for culling

    def intersect(self, o, d):
        """Slab test of the ray against the box in its local frame.

        Parameters
        ----------
        o : tuple of 3 arrays
            Ray origins (x, y, z), mm.
        d : tuple of 3 arrays
            Ray directions (unit vectors).

        Returns
        -------
        numpy.ndarray
            Ray parameter t of the nearest hit in front of the origin, ``inf`` where the ray misses.
        """
        lo, ld = self.local(o), self.to_local_dir(d)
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

    def normal(self, p):
        """The normal of the face each point lies on.

        Parameters
        ----------
        p : tuple of 3 arrays
            Points (x, y, z) on the surface, mm.

        Returns
        -------
        tuple of 3 arrays
            The unit outward normal at every point.
        """
        lp = self.local(p)
        ratios = np.stack([np.abs(lp[k]) / self.half[k] for k in range(3)])
        axis = np.argmax(ratios, axis=0)
        ln = [np.where(axis == k, np.sign(lp[k]), 0.0) for k in range(3)]
        return self.to_world_dir(ln)


class Cylinder:
    """Closed cylinder: ``center``, ``radius``, ``half_length`` along the unit ``axis``, or lying
    (a horizontal axis) at ``yaw`` degrees about z where ``yaw`` is given."""

    def __init__(self, center, radius: float, half_length: float, material: Material, axis=(0.0, 0.0, 1.0),
                 yaw: float | None = None):
        self.center, self.r, self.hl = tuple(map(float, center)), float(radius), float(half_length)
        self.material = material
        self.a = _normalize(axis if yaw is None else (*_cos_sin_deg(yaw), 0.0))
        self.u, self.v = _basis(self.a, (0.0, 0.0, 1.0))
        self.bound = (self.center, math.sqrt(self.r * self.r + self.hl * self.hl) * 1.001 + 1.0)

    def _split(self, w):
        a = self.a
        wa = w[0] * a[0] + w[1] * a[1] + w[2] * a[2]
        return wa, (w[0] - wa * a[0], w[1] - wa * a[1], w[2] - wa * a[2])

    def intersect(self, o, d):
        """Ray against the side and the two caps of the cylinder.

        Parameters
        ----------
        o : tuple of 3 arrays
            Ray origins (x, y, z), mm.
        d : tuple of 3 arrays
            Ray directions (unit vectors).

        Returns
        -------
        numpy.ndarray
            Ray parameter t of the nearest hit in front of the origin, ``inf`` where the ray misses.
        """
        wa, wp = self._split(tuple(o[i] - self.center[i] for i in range(3)))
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

    def normal(self, p):
        """Radial normal on the side, axial on the caps.

        Parameters
        ----------
        p : tuple of 3 arrays
            Points (x, y, z) on the surface, mm.

        Returns
        -------
        tuple of 3 arrays
            The unit outward normal at every point.
        """
        wa, wp = self._split(tuple(p[i] - self.center[i] for i in range(3)))
        radial = np.sqrt(wp[0] * wp[0] + wp[1] * wp[1] + wp[2] * wp[2])
        on_cap = np.abs(np.abs(wa) - self.hl) < np.abs(radial - self.r)
        safe = np.where(radial > 0, radial, 1.0)
        sign = np.sign(wa)
        return tuple(np.where(on_cap, sign * self.a[k], wp[k] / safe) for k in range(3))

    def local(self, p):
        """Coordinates in the cylinder's (u, v, axis) frame.

        Parameters
        ----------
        p : tuple of 3 arrays
            Points (x, y, z) on the surface, mm.

        Returns
        -------
        tuple of 3 arrays
            The points in the primitive's own frame (texture coordinates), mm.
        """
        return _coords(p, self.center, (self.u, self.v, self.a))


class Ellipsoid(_YawFrame):
    """Ellipsoid with semi-axes ``radii`` (x, y, z) in a frame rotated by ``yaw`` about z."""

    def __init__(self, center, radii, material: Material, yaw: float = 0.0):
        super().__init__(center, yaw)
        self.radii, self.material = tuple(map(float, radii)), material
        self.bound = (self.center, max(self.radii) * 1.001 + 1.0)

    def intersect(self, o, d):
        """Ray against the ellipsoid (a unit sphere after scaling the local axes).

        Parameters
        ----------
        o : tuple of 3 arrays
            Ray origins (x, y, z), mm.
        d : tuple of 3 arrays
            Ray directions (unit vectors).

        Returns
        -------
        numpy.ndarray
            Ray parameter t of the nearest hit in front of the origin, ``inf`` where the ray misses.
        """
        lo, ld = self.local(o), self.to_local_dir(d)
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

    def normal(self, p):
        """The gradient normal of the ellipsoid.

        Parameters
        ----------
        p : tuple of 3 arrays
            Points (x, y, z) on the surface, mm.

        Returns
        -------
        tuple of 3 arrays
            The unit outward normal at every point.
        """
        lp = self.local(p)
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
    max_range_mm: float = 4000.0     # structured light: no depth beyond this range
    rgb_noise: int = 2               # +- integer sensor noise on each RGB channel
    disparity_window: int = 0        # structured light: block-matching window (px) that blurs disparity, 0 = none
    noise_window: int = 0            # structured light: matching noise correlated over this window (px), 0 = white
    subpixel: int = 8                # structured light: disparity resolution, 1 / subpixel px
    chroma_noise: float = 0.0        # colour camera: deviation of Cb / Cr noise per 2 x 2 block (4:2:0), 0 = none
    description: str = ""
    exercises: list[str] = field(default_factory=list)
    width: int = WIDTH
    height: int = HEIGHT

    @property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics(FX, FY, CX, CY).scaled(self.width / WIDTH, self.height / HEIGHT)

    @property
    def designed_objects(self) -> int:
        return len({o.label for o in self.objects if o.label > 0})


# --------------------------------------------------------------- materials and supports the recipes share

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

    def object(self, texture: str | None = None) -> Material:
        base = PALETTE[self.order[self.next % len(PALETTE)]]
        self.next += 1
        jitter = self.rng.uniform(0.9, 1.05)
        color = tuple(min(1.0, c * jitter) for c in base)
        texture = texture or TEXTURES[self.rng.integer(0, len(TEXTURES))]
        second = PALETTE[self.order[(self.next + 5) % len(PALETTE)]]
        two_colour = texture in ("stripes", "checker")
        return Material(color=color, texture=texture, color2=second if two_colour else None,
                        scale=self.rng.uniform(8.0, 22.0), axis=self.rng.integer(0, 3),
                        amount=1.0 if two_colour else 0.8, seed=self.rng.integer(0, 1 << 30))


def _noise(rng: _Rand, color, color2, scale: float, amount: float = 1.0, **extra) -> Material:
    """A value-noise material with its noise seed drawn from ``rng``."""
    return Material(color, color2, "noise", scale, amount=amount, seed=rng.integer(0, 1 << 30), **extra)


def _room(rng: _Rand, floor_z: float, wall_y: float, floor=((0.55, 0.55, 0.58), (0.42, 0.42, 0.46), 30.0),
          wall=((0.86, 0.84, 0.78), (0.78, 0.76, 0.70), 80.0, 0.6), jitter: float = 0.0,
          wall_kind: str = "wall") -> list[SceneObject]:
    """A floor at ``floor_z`` and a wall at ``wall_y`` (+- ``jitter``, drawn after the floor's noise seed)."""
    floor_plane = Plane((0.0, 0.0, floor_z), (0.0, 0.0, 1.0), _noise(rng, *floor))
    wall_y = wall_y + rng.uniform(-jitter, jitter) if jitter else wall_y
    wall_plane = Plane((0.0, wall_y, 0.0), (0.0, -1.0, 0.0), _noise(rng, *wall))
    return [SceneObject([floor_plane], 0, "floor"), SceneObject([wall_plane], 0, wall_kind)]


def _wood(seed: int, color=(0.62, 0.45, 0.30), color2=(0.45, 0.30, 0.19)) -> Material:
    return Material(color=color, color2=color2, texture="wood", scale=18.0, axis=0, amount=1.0, seed=seed)


def _table(rng: _Rand, center=(0.0, 100.0), half=(650.0, 450.0)) -> SceneObject:
    top = Box((center[0], center[1], -20.0), (half[0], half[1], 20.0), _wood(rng.integer(0, 1 << 30)))
    return SceneObject([top], 0, "table")
