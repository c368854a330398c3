"""The ray caster of the synthetic generator: nearest hit, shading, shadows and the
structured-light sensor model."""
from __future__ import annotations

import numpy as np

from ..scene import relabel_consecutive
from .primitives import _SHADOW_OFFSET, SceneSpec, _cross, _normalize, _Rand, value_noise


def camera_frame(position, target) -> tuple[tuple, tuple, tuple]:
    """(right, down, forward) unit vectors of a camera at ``position`` looking at ``target``
    with world z up (OpenCV convention: x right, y down, z forward).

    Parameters
    ----------
    position : tuple of 3 float
        Camera centre (mm, world frame, z up).
    target : tuple of 3 float
        The point it looks at.

    Returns
    -------
    (right, down, forward)
        Three unit vectors (tuples).
    """
    forward = _normalize(tuple(t - p for t, p in zip(target, position)))
    right = _normalize(_cross(forward, (0.0, 0.0, 1.0)))
    down = _cross(forward, right)
    return right, down, forward


def _bounded_intersect(prim, o, d, n: int) -> np.ndarray:
    """``prim.intersect`` evaluated only on the rays that pass its bounding sphere (a speed-up
    only: the culled rays miss, and the kept ones get exactly the same elementwise arithmetic)."""
    if not hasattr(prim, "bound"):
        return np.broadcast_to(prim.intersect(o, d), (n,))
    (cx, cy, cz), radius = prim.bound  # a sphere that holds the primitive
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


def _ray_params(primitives, o, d) -> np.ndarray:
    """(primitives, rays): the ray parameter t of each primitive's nearest hit, ``inf`` where it misses."""
    # 0-d / 1-d float64 arrays, so a zero direction component divides to inf, not ZeroDivisionError.
    o, d = (tuple(np.asarray(c, np.float64) for c in v) for v in (o, d))
    n = np.broadcast(o[0], d[0]).size
    return np.array([_bounded_intersect(prim, o, d, n) for prim in primitives])


def _surface_attributes(primitives, index, p, d, n_pixels: int):
    """Per pixel: the unit normal (facing the camera; planes are two-sided), the albedo, the
    specular strength and whether the material drops structured-light depth."""
    n, albedo = np.zeros((3, n_pixels)), np.full((3, n_pixels), 0.5)
    specular, reflective = np.zeros(n_pixels), np.zeros(n_pixels, bool)
    for kprim, prim in enumerate(primitives):
        sel = index == kprim
        if not sel.any():
            continue
        ps = tuple(c[sel] for c in p)
        n[:, sel] = prim.normal(ps)
        albedo[:, sel] = prim.material.albedo(*prim.local(ps))
        specular[sel] = prim.material.specular
        reflective[sel] = prim.material.reflective_holes
    facing = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
    return n * np.where(facing > 0, -1.0, 1.0), albedo, specular, reflective


def render(spec: SceneSpec) -> dict[str, np.ndarray]:
    """Ray-cast ``spec``: returns rgb (H, W, 3) uint8, depth (H, W) uint16 mm, labels (H, W)
    int32 (consecutive 1..K, 0 = support) and ``depth_clean`` (float64, before the sensor model).

    Parameters
    ----------
    spec : SceneSpec
        The scene.

    Returns
    -------
    dict of numpy.ndarray
        ``rgb``, ``depth``, ``labels`` and ``depth_clean`` as described above.
    """
    rng = _Rand(spec.seed * 7919 + 17)
    h, w = spec.height, spec.width
    k = spec.intrinsics
    right, down, forward = camera_frame(spec.camera_position, spec.camera_target)
    v, u = (a.ravel().astype(np.float64) for a in np.indices((h, w)))
    xn, yn = (u - k.cx) / k.fx, (v - k.cy) / k.fy
    # Ray directions with a unit forward component, so the ray parameter t *is* the camera z.
    d = tuple(right[i] * xn + down[i] * yn + forward[i] for i in range(3))
    o = tuple(float(c) for c in spec.camera_position)

    primitives = [prim for obj in spec.objects for prim in obj.primitives]
    prim_labels = np.array([obj.label for obj in spec.objects for _ in obj.primitives], np.int64)
    ts = _ray_params(primitives, o, d)
    t = ts.min(axis=0)
    hit = np.isfinite(t)
    index = np.where(hit, ts.argmin(axis=0), -1)
    labels = np.where(hit, prim_labels[np.maximum(index, 0)], 0)
    p = tuple(o[i] + np.where(hit, t, 0.0) * d[i] for i in range(3))

    n, albedo, specular, reflective = _surface_attributes(primitives, index, p, d, h * w)

    rgb, origin, highlight = _shade(spec, primitives, hit, p, d, n, albedo, specular)
    rgb8 = _colour_sensor(spec, rng, rgb, h, w)

    z = np.where(hit, t, 0.0)
    if spec.sensor not in ("clean", "structured_light"):
        raise ValueError(f"sensor: expected 'clean' or 'structured_light', got {spec.sensor!r}")
    depth = z if spec.sensor == "clean" else _structured_light(spec, rng, primitives, z, hit, origin, right,
                                                               reflective, highlight, p)
    return {"rgb": rgb8, "depth": np.clip(np.floor(depth + 0.5), 0, 65535).astype(np.uint16).reshape(h, w),
            "labels": relabel_consecutive(labels.reshape(h, w)), "depth_clean": z.reshape(h, w)}


def _shade(spec: SceneSpec, primitives, hit, p, d, n, albedo, specular):
    """Lambert shading with hard shadows and a Blinn-Phong highlight, per ray.

    Returns the (h * w, 3) colours in [0, 1] (0 where no ray hits), the shadow rays' origins (each hit
    point moved off its surface along the normal) and the highlight term, which the depth sensor reuses.
    """
    light = _normalize(spec.light_direction)
    lambert = np.maximum(n[0] * light[0] + n[1] * light[1] + n[2] * light[2], 0.0)
    origin = tuple(p[i] + _SHADOW_OFFSET * n[i] for i in range(3))
    lit_candidates = hit & (lambert > 0)
    shadow = np.ones(hit.shape, bool)
    if lit_candidates.any():
        sub_o = tuple(c[lit_candidates] for c in origin)
        shadow[lit_candidates] = np.isfinite(_ray_params(primitives, sub_o, light)).any(axis=0)
    lit = np.where(shadow, 0.0, 1.0)

    # Blinn-Phong highlight: half vector between the light and the view direction.
    inv_len = 1.0 / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    hv = [light[i] - d[i] * inv_len for i in range(3)]
    hv_len = np.sqrt(hv[0] * hv[0] + hv[1] * hv[1] + hv[2] * hv[2])
    highlight = np.maximum((n[0] * hv[0] + n[1] * hv[1] + n[2] * hv[2]) / hv_len, 0.0)  # n.h
    for _ in range(5):  # (n.h)^32 by repeated squaring (exact, no pow)
        highlight = highlight * highlight

    shade = spec.ambient + (1.0 - spec.ambient) * lambert * lit
    rgb = np.sqrt(np.clip(albedo * albedo * shade + specular * highlight * lit, 0.0, 1.0)).T.copy()
    rgb[~hit] = 0.0
    return rgb, origin, highlight


def _colour_sensor(spec: SceneSpec, rng: _Rand, rgb: np.ndarray, h: int, w: int) -> np.ndarray:
    """(h * w, 3) float colours in [0, 1] -> (h, w, 3) uint8: 8-bit rounding, the +-``rgb_noise``
    integer jitter of every channel and, when ``chroma_noise`` > 0, the 4:2:0 chroma noise."""
    rgb8 = np.floor(rgb * 255.0 + 0.5)
    if spec.rgb_noise:
        rgb8 = rgb8 + (np.floor(rng.random((h * w, 3)) * (2 * spec.rgb_noise + 1)) - spec.rgb_noise)
    if spec.chroma_noise > 0:
        rgb8 = rgb8 + _chroma_noise(h, w, spec.chroma_noise, _Rand(spec.seed * 7919 + 23))
    return np.clip(np.floor(rgb8 + 0.5), 0, 255).astype(np.uint8).reshape(h, w, 3)


def _chroma_noise(h: int, w: int, sigma: float, rng: _Rand) -> np.ndarray:
    """(h * w, 3) colour noise of a consumer RGB-D camera's colour stream: the camera sends
    YCbCr 4:2:0, one Cb / Cr sample per 2 x 2 pixels, so its chroma noise is shared by each
    2 x 2 block and is stronger than the luma noise (Bayer demosaicing interpolates colour
    from a quarter of the photosites). Cb / Cr noise of deviation ``sigma`` (8-bit units) is
    drawn per block and turned into R, G, B offsets that leave the BT.601 luma unchanged
    (own random stream, so the depth noise of a scene does not change with it)."""
    bh, bw = (h + 1) // 2, (w + 1) // 2
    cb, cr = (np.repeat(np.repeat(sigma * rng.normal((bh, bw)), 2, axis=0), 2, axis=1)[:h, :w].ravel()
              for _ in range(2))
    dr, db = 1.402 * cr, 1.772 * cb
    dg = -(0.299 * dr + 0.114 * db) / 0.587
    return np.stack([dr, dg, db], axis=1)


def _structured_light(spec, rng, primitives, z, hit, origin, right, reflective, highlight, p):
    """A Kinect / Xtion-like depth sensor on top of the exact depth ``z`` (mm).

    * projector shadow: points the projector (75 mm to the right of the camera) cannot see
      get no depth, which leaves holes beside the right-hand edges of objects;
    * disparity d = f b / z with Gaussian noise (0.08 px) quantised to 1/``spec.subpixel`` px
      (1/8 by default), so depth noise grows with z^2 (about 3 mm at 1 m); the noise is white,
      or shared by the pixels of a ``spec.noise_window`` block (what a correlation window
      does: real OCID / HIOD frames show steps of 0-2 mm between neighbours and almost no
      jumps over 8 mm on smooth surfaces, which white noise of that size does not give);
    * dropouts: half of the pixels at depth discontinuities, 0.2 % speckle, and highlights /
      patches on reflective materials ("reflections from the surface of a bag", Sec. IV-E);
    * block matching (``spec.disparity_window`` > 1 px): disparity is the mean over a square
      window of the valid pixels, as a correlation window sees it, so narrow valleys between
      touching objects fill in and depth edges are smeared over a few pixels;
    * range: 450 mm to ``spec.max_range_mm`` (4 m by default), and no depth in a thin band at the left, right and bottom
      borders (as in registered Kinect / Xtion frames).
    """
    h, w = spec.height, spec.width
    fx, baseline = spec.intrinsics.fx, 75.0  # the projector sits 75 mm to the right of the camera
    projector = tuple(spec.camera_position[i] + baseline * right[i] for i in range(3))
    valid = hit.copy()
    sel = np.flatnonzero(hit)
    sub_o = tuple(c[sel] for c in origin)
    to_proj = tuple(projector[i] - sub_o[i] for i in range(3))
    valid[sel] &= ~(_ray_params(primitives, sub_o, to_proj) < 1.0).any(axis=0)

    disparity = np.where(valid, fx * baseline / np.where(valid, z, 1.0), 0.0)
    if spec.disparity_window > 1:
        disparity = _window_mean(disparity.reshape(h, w), valid.reshape(h, w), spec.disparity_window).ravel()
    noise = 0.08 * rng.normal(h * w)
    if spec.noise_window > 1:
        # A correlation window matches a whole block, so its error is shared by the block's
        # pixels: the mean of k x k white fields, rescaled (x k) to the same 0.08 px deviation.
        k = spec.noise_window
        noise = k * _window_mean(noise.reshape(h, w), np.ones((h, w), bool), k).ravel()
    disparity = disparity + noise
    quantised = np.floor(disparity * spec.subpixel + 0.5) / spec.subpixel
    depth = np.where(valid & (quantised > 0), fx * baseline / np.where(quantised > 0, quantised, 1.0), 0.0)

    zz = z.reshape(h, w)
    edge = np.zeros((h, w), bool)
    threshold = np.maximum(20.0, 0.03 * zz)
    for zs, ts, es in ((zz, threshold, edge), (zz.T, threshold.T, edge.T)):  # rows, then columns (views)
        step = np.abs(zs[1:] - zs[:-1]) > np.minimum(ts[1:], ts[:-1])
        es[1:] |= step
        es[:-1] |= step
    drop = (edge.ravel() & (rng.random(h * w) < 0.5)) | (rng.random(h * w) < 0.002)
    if reflective.any():
        rsel = np.flatnonzero(reflective)
        patches = value_noise(p[0][rsel], p[1][rsel], p[2][rsel], 25.0, spec.seed + 99)
        drop[rsel] |= (highlight[rsel] > 0.2) | (patches > 0.68)
    depth = np.where(drop | (depth < 450.0) | (depth > spec.max_range_mm), 0.0, depth).reshape(h, w)
    # Registration border: the depth-to-colour warp leaves no depth in a few edge columns / rows.
    border = max(1, w // 80)
    depth[:, :border] = 0.0
    depth[:, w - max(1, border // 2):] = 0.0
    depth[h - max(1, border // 2):, :] = 0.0
    return depth.ravel()


def _window_mean(values: np.ndarray, valid: np.ndarray, window: int) -> np.ndarray:
    """Mean of ``values`` over the valid pixels of a ``window`` x ``window`` square around each
    valid pixel (invalid pixels stay 0). Sums of shifted copies in a fixed order: exact and the
    same on every machine (no reductions whose order depends on SIMD kernels)."""
    h, w = values.shape
    r0 = (window - 1) // 2
    pad = ((r0, window - 1 - r0), (r0, window - 1 - r0))
    pv = np.pad(np.where(valid, values, 0.0), pad)
    pc = np.pad(valid.astype(np.float64), pad)
    total, count = np.zeros((h, w)), np.zeros((h, w))
    for dy in range(window):
        for dx in range(window):
            total = total + pv[dy:dy + h, dx:dx + w]
            count = count + pc[dy:dy + h, dx:dx + w]
    return np.where(valid, total / np.maximum(count, 1.0), 0.0)
