"""Platform-independent scalar maths and seeded random numbers of the synthetic generator.

Every value here is bit-for-bit the same on every machine (see the package docstring)."""
from __future__ import annotations

import math

import numpy as np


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
    for dx in (0, 1):
        wx = tx if dx else 1.0 - tx
        for dy in (0, 1):
            wy = ty if dy else 1.0 - ty
            for dz in (0, 1):
                wz = tz if dz else 1.0 - tz
                out = out + wx * wy * wz * _hash_noise(ix + dx, iy + dy, iz + dz, seed)
    return out
