"""Stage-2 stand-in: hand-crafted patch cues in the shape of DINOv2's last attention layer.

DINOv2 gives, per head of its last block, the CLS token's attention over the patches
(high on salient objects, low on background) and a key vector per patch (similar for
similar-looking patches). ZISVFM uses both: entropy weights heads by how focused their
attention is (Eq. (1)-(2)), the least-attended patch is the background patch (Eq. (3)),
and cosine similarity of the weighted keys to it scores every mask (Eq. (4)-(5)).

:class:`HandcraftedPatchDescriptor` fills the same two arrays from six interpretable
cues, one per "head" (five object-focused appearance cues and one diffuse layout cue),
on the same 14-pixel patch grid (image padded at the bottom and right to a multiple of
14; 480 x 640 -> 35 x 46 patches):

=====================  ==========================================================
head                   patch descriptor (its "key")
=====================  ==========================================================
``colour``             mean CIELAB L*, a*, b*
``chroma``             mean and spread of a*, b*
``texture``            8-bin histogram of gradient orientations (weighted by |grad L*|,
                       bins centred on 0, 22.5, 45, ... degrees)
``gradient energy``    mean / spread of |grad L*| and mean |grad a*| + |grad b*|
``local contrast``     spread of L* and its 10-90 percentile range
``layout``             patch row, patch column, large-scale brightness (L* blurred
                       with sigma = 1/8 of the image side): where the patch is and
                       how the room light falls there (diffuse, see below)
=====================  ==========================================================

Keys: each feature first loses its planar trend over the frame (:func:`robust_trend`, a
robust fit of a + b row + c column): a room light falls off across a table, and a camera's
white balance drifts towards the corners, so that one table patch differs from another at
the far end by more than a dark binder differs from the table around it. Then each feature
is turned into a robust z-score against the whole image (minus the
image median, divided by the robust spread of the ``core_share`` = 30 % of the patches
nearest to the median, :func:`robust_z`; with 50 % this would be 1.4826 x the median
absolute deviation, which a frame of table, wall and floor inflates, so that a dark box
on a grey table would sit only a deviation or two from the median), the head's z-vector is
divided by :data:`SPREAD` * sqrt(#features), and a constant 1 is prepended:
``key = [1, u]``, ``u = z / (SPREAD sqrt(D))``. The median patch (the background, which covers
most of a tabletop image) has key ~ [1, 0], so its cosine similarity to another patch is
1 / |key|: about 0.9 for other background patches, whose z-scores are of order 1, and
below tau = 0.47 for objects, which sit many deviations away from the median.

Keys are bounded: ``u`` is shortened to length :data:`KEY_BOUND` = 5 where it is longer, so no
head's cosine to the background falls below 1 / sqrt(26) ~ 0.2. DINOv2's keys, computed after a
layer norm, are bounded too and share a large common part; unbounded z-scores, which grow without
limit on clean synthetic colours, would put every distinct object at ~0.03, where tau changes nothing.

Frequent appearances count as background: a patch's z-vector is multiplied by a rarity
gain that is ~1 when few patches look like it and falls to 0 when more than twice
``common_share`` (4 %) of the patches do (:func:`rarity_gain`, kernel density in the
z-space), so a second large background surface (a wall behind the table, a white
sheet on a shelf, the table's front edge) is not mistaken for an object because it is
far from the median. Only look-alikes at least ``rarity_radius`` = 5 patches (70 px)
away count (:func:`far_pairs`): a surface repeats its appearance across the frame, a
large compact object (a box covering 4 % of the image) only within itself, and is no
longer treated as common because it is large.

Attention: a head's distinctiveness of patch p is log(1 + RMS z-score); the attention
row is softmax(distinctiveness / TEMPERATURE), one distribution over the patches per
head. Cues on which the objects stand out strongly give a peaked row (low entropy,
large Eq. (2) weight); cues on which background and objects look alike give a flat row.

The ``layout`` head plays the part of the DINOv2 heads that are *not* object-centric
(paper Sec. III-D, Fig. 3): their attention spreads over the whole frame, background
included, and their keys encode where a patch is rather than what it shows. Its cue is
a smooth field (position and large-scale shading change slowly and say nothing about
objects), so its distinctiveness varies gently over the frame and, with the higher
:data:`LAYOUT_TEMPERATURE`, its attention row is close to uniform: the highest entropy of
the six heads, hence the smallest Eq. (2) weight. Its key is deliberately unreliable for
the background test: two table patches at opposite ends of the frame, or one in the
light and one in the shade, get different layout keys, so without entropy weighting a
large background mask far from the background patch of Eq. (3) scores below tau and
survives (lower precision, Table IV "w/o"). It gets no rarity gain (every value of a
smooth field is shared by a band of patches, the gain would simply erase it) and its
key is scaled by ``layout_gain`` so that its pull is comparable to the appearance
heads'. With Eq. (2), its smaller weight shrinks that pull below the threshold and the
focused heads decide (Table IV "w": higher precision).

This is *not* DINOv2: it knows nothing about objects, only how unusual each patch looks
compared with the rest of the image.
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy.special import softmax

from ..models.interfaces import PatchFeatures
from ..validation import as_rgb_image, check_bool, check_int, check_number

HEAD_NAMES = ("colour", "chroma", "texture", "gradient energy", "local contrast", "layout")
#: The diffuse, not object-centric head (module docstring).
LAYOUT_HEAD = "layout"
N_ORIENTATION_BINS = 8


def _blocks(channel: np.ndarray, k: int) -> np.ndarray:
    """(H, W) -> (h, w, k*k) pixel values of each patch."""
    h, w = channel.shape[0] // k, channel.shape[1] // k
    return channel.reshape(h, k, w, k).transpose(0, 2, 1, 3).reshape(h, w, k * k)


def patch_cues(rgb: np.ndarray, patch_size: int = 14) -> dict[str, np.ndarray]:
    """The raw descriptor of every patch for every head: name -> (h, w, D_head).

    Parameters
    ----------
    rgb : (H, W, 3) uint8
        The image.
    patch_size : int
        Patch side (14 as DINOv2).

    Returns
    -------
    dict
        Head name -> (h, w, D_head) float64 cue vectors.
    """
    k = patch_size
    # Edge replication to a multiple of k at the bottom and right adds no artificial edge
    # (DINOv2 pads its normalised input with zeros).
    img = cv2.copyMakeBorder(rgb, 0, -rgb.shape[0] % k, 0, -rgb.shape[1] % k, cv2.BORDER_REPLICATE)
    # float64 after the conversion: the gradients and their angles must not depend on which SIMD
    # kernels numpy / OpenCV dispatch (float32 arctan2 differs in the last bit between them).
    lab = cv2.cvtColor(img.astype(np.float32) / 255.0, cv2.COLOR_RGB2LAB).astype(np.float64)
    L, a, b = lab[..., 0], lab[..., 1], lab[..., 2]
    gx = cv2.Sobel(L, cv2.CV_64F, 1, 0, ksize=3)
    gy = cv2.Sobel(L, cv2.CV_64F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)
    chroma_grad = sum(np.abs(cv2.Sobel(c, cv2.CV_64F, dx, 1 - dx)) for c in (a, b) for dx in (1, 0))
    # Unsigned orientation bins centred on multiples of 180 / 8 degrees, so the orientations
    # drawn and man-made edges take most often (0, 45, 90, 135) fall mid-bin, never on an
    # edge where the last bit of arctan2 would decide.
    bins = np.floor(np.arctan2(gy, gx) % np.pi / np.pi * N_ORIENTATION_BINS + 0.5).astype(int) % N_ORIENTATION_BINS

    Lb, ab, bb, Mb = (_blocks(c, k) for c in (L, a, b, mag))
    hist = np.stack([(Mb * (_blocks(bins, k) == i)).mean(axis=-1) for i in range(N_ORIENTATION_BINS)], axis=-1)
    p10, p90 = np.percentile(Lb, [10, 90], axis=-1)
    # layout: patch row and column in [0, 1] and the large-scale illumination (L* low-passed
    # with sigma = 1/8 of the longer side: a lamp's fall-off, a shadowed half of the table).
    h, w = L.shape[0] // k, L.shape[1] // k
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    shading = _blocks(cv2.GaussianBlur(L, (0, 0), max(L.shape) / 8.0), k).mean(-1)
    return {
        "colour": np.stack([Lb.mean(-1), ab.mean(-1), bb.mean(-1)], -1),
        "chroma": np.stack([ab.mean(-1), bb.mean(-1), ab.std(-1), bb.std(-1)], -1),
        "texture": np.sqrt(hist),
        "gradient energy": np.stack([Mb.mean(-1), Mb.std(-1), _blocks(chroma_grad, k).mean(-1)], -1),
        "local contrast": np.stack([Lb.std(-1), p90 - p10], -1),
        "layout": np.stack([rows / max(h - 1, 1), cols / max(w - 1, 1), shading], -1),
    }


def robust_trend(features: np.ndarray, grid_shape: tuple[int, int], iterations: int = 8,
                 cutoff: float = 4.685) -> np.ndarray:
    """The planar trend a + b row + c column of every feature over the patch grid, fitted robustly.

    Iteratively reweighted least squares with Tukey's biweight (weight (1 - u^2)^2 for
    |u| < 1, 0 beyond; u = residual / (``cutoff`` x 1.4826 MAD), the standard 95 %-efficient
    constant), started from the median. The biweight redescends: patches beyond the cutoff
    (the objects, which may cover a third of a tabletop frame) get no weight at all, so the
    fit follows the support surfaces. Hand-written because SciPy's robust losses
    (``scipy.optimize.least_squares``: Huber, soft-L1, Cauchy) never give a patch zero weight,
    and scikit-image's RANSAC would need a residual threshold per feature.

    Parameters
    ----------
    features : (N_p, D) float64
        One feature vector per patch, row-major over the grid.
    grid_shape : (h, w)
        The patch grid, h * w = N_p.
    iterations : int
        Reweighting steps.
    cutoff : float
        Tukey's c, in robust deviations of the residuals.

    Returns
    -------
    numpy.ndarray
        (N_p, D) the fitted trend; ``features - trend`` is what the z-scores see.
    """
    h, w = grid_shape
    rows, cols = np.divmod(np.arange(h * w), w)
    design = np.stack([np.ones(h * w), rows / max(h - 1, 1) - 0.5, cols / max(w - 1, 1) - 0.5], axis=1)
    trend = np.empty_like(features)
    for j in range(features.shape[1]):
        y = features[:, j]
        fit = np.full_like(y, np.median(y))
        for _ in range(iterations):
            u = (y - fit) / (cutoff * 1.4826 * np.median(np.abs(y - fit)) + 1e-12)
            root_weight = np.where(np.abs(u) < 1.0, 1.0 - u * u, 0.0)   # sqrt of the biweight
            fit = design @ np.linalg.lstsq(design * root_weight[:, None], y * root_weight, rcond=None)[0]
        trend[:, j] = fit
    return trend


def robust_z(features: np.ndarray, floor: float = 1e-3, core_share: float = 0.5) -> np.ndarray:
    """(N_p, D) -> robust z-scores: (f - median) / scale, the scale the robust deviation of the
    patches nearest to the median, floored at ``floor`` x the feature's overall scale so a
    perfectly uniform background does not divide by zero.

    With ``core_share = 0.5`` the scale is 1.4826 MAD (the median absolute deviation). A
    smaller share measures the spread on the ``core_share`` of the patches closest to the
    median only, i.e. on the dominant surface (the table) rather than on the mix of
    table, wall and floor: scale = q-quantile of |f - median| / Phi^-1((1 + q) / 2), which
    is the standard deviation for Gaussian data at any q.

    Parameters
    ----------
    features : (N_p, D) float64
        One feature vector per patch.
    floor : float
        Lower bound of the scale, relative to the feature's largest magnitude.
    core_share : float in (0, 1)
        The share q of patches the spread is measured on (0.5: the MAD).

    Returns
    -------
    numpy.ndarray
        (N_p, D) robust z-scores.
    """
    from scipy.stats import norm

    med = np.median(features, axis=0)
    deviation = np.abs(features - med)
    spread = np.quantile(deviation, core_share, axis=0) / norm.ppf(0.5 + 0.5 * core_share)
    scale = np.maximum(spread, floor * (np.abs(features).max(axis=0) + 1e-6))
    return (features - med) / scale


def far_pairs(grid_shape: tuple[int, int], radius: float) -> np.ndarray:
    """(N_p, N_p) bool: the patch pairs at least ``radius`` patches apart (centre to centre).

    Parameters
    ----------
    grid_shape : (h, w) patch grid.
    radius : distance in patches; integer arithmetic on squared distances (exact).

    Returns
    -------
    (N_p, N_p) bool
    """
    rows, cols = np.divmod(np.arange(grid_shape[0] * grid_shape[1]), grid_shape[1])
    d2 = (rows[:, None] - rows[None, :]) ** 2 + (cols[:, None] - cols[None, :]) ** 2
    return d2 >= float(radius) ** 2


def rarity_gain(z: np.ndarray, bandwidth: float, common_share: float, far: np.ndarray | None = None) -> np.ndarray:
    """The rarity gain of every patch: ~1 for rare appearances, 0 for common ones.

    exp(-share / common_share), cut linearly to 0 between one and two ``common_share``, where
    share is the share of the image's patches that look like the patch (a Gaussian kernel
    of width ``bandwidth`` in the z-space, summed and divided by N_p). This is the
    global-contrast saliency prior (Cheng et al., CVPR 2011): what covers a large part of
    the image is background, even when it is not the median. With ``far`` only look-alikes
    *away* from the patch count, so an appearance is common when it recurs across the frame
    (a table, a wall), not when one large compact object repeats it within itself.

    Parameters
    ----------
    z : (N_p, D) float64 robust z-scores.
    bandwidth : width of the Gaussian kernel in the z-space (RMS deviations).
    common_share : the share at which the gain is exp(-1) (it is 0 from twice that on).
    far : optional (N_p, N_p) bool, the pairs that count (:func:`far_pairs`); None: all pairs.

    Returns
    -------
    (N_p,) float64 in [0, 1]
    """
    sq = np.sum(z * z, axis=1)
    kernel = np.exp(-np.maximum(sq[:, None] + sq[None, :] - 2.0 * z @ z.T, 0.0) / (2.0 * bandwidth ** 2))
    share = (kernel if far is None else np.where(far, kernel, 0.0)).mean(axis=1) / common_share
    return np.exp(-share) * np.clip(2.0 - share, 0.0, 1.0)


#: Softmax temperature of the appearance heads' attention rows (smaller = more peaked) and of
#: the diffuse ``layout`` head (larger = flatter); robust deviations that count as "one unit"
#: in a key (larger = background patches more similar to each other and to objects); width of
#: the rarity gain's kernel (:func:`rarity_gain`); the largest length of a head's key part
#: after the common 1 (module docstring: a head's cosine to the background is >= 1 / sqrt(26)).
TEMPERATURE, LAYOUT_TEMPERATURE, SPREAD, BANDWIDTH, KEY_BOUND = 0.25, 2.0, 2.0, 0.5, 5.0


class HandcraftedPatchDescriptor:
    """Weight-free STAND-IN for DINOv2's last-layer CLS attention and patch keys.

    patch_size: 14 like DINOv2. layout_gain: scale of the layout head's key (0 makes its key
    [1, 0] everywhere, i.e. harmless). The softmax temperatures, the key's unit and the
    rarity kernel's width are the module's constants (:data:`TEMPERATURE`, ...).
    core_share: share of the patches the z-scores' spread is measured on (:func:`robust_z`;
    0.5 = the MAD). rarity_radius: look-alikes nearer than this many patches do not make
    an appearance common (None: all count, as before issue 13).
    common_share: the rarity gain (module docstring); ``common_share=None``
    turns it off. detrend: remove each appearance feature's planar trend over the frame
    before the z-scores (:func:`robust_trend`; False: as before issue 13's fourth round).
    Output: :class:`~zisvfm_lite.models.interfaces.PatchFeatures` with 6 heads
    (:data:`HEAD_NAMES`), keys of dimension 1 + 8 (shorter cue vectors are zero-padded,
    which does not change any cosine), ``attention_mass`` all ones.
    """

    name = "stand-in: hand-crafted patch cues (colour, chroma, texture, gradients, contrast, layout), not DINOv2"
    is_standin = True

    def __init__(self, patch_size: int = 14, common_share: float | None = 0.04, layout_gain: float = 2.4,
                 rarity_radius: float | None = 5.0, core_share: float = 0.3, detrend: bool = True):
        self.patch_size = check_int(patch_size, "patch_size", minimum=2)
        self.layout_gain = check_number(layout_gain, "layout_gain", 0.0)
        self.common_share = None if common_share is None else check_number(
            common_share, "common_share", 0.0, 1.0, low_open=True, hint=" or None")
        self.rarity_radius = None if rarity_radius is None else check_number(
            rarity_radius, "rarity_radius", 0.0, hint=" of patches or None")
        self.core_share = check_number(core_share, "core_share", 0.0, 1.0, low_open=True, high_open=True)
        self.detrend = check_bool(detrend, "detrend")
        self.head_names = list(HEAD_NAMES)

    def describe(self, rgb: np.ndarray) -> PatchFeatures:
        """The stand-in's last-layer attention and keys for one image (see the module docstring).

        Parameters
        ----------
        rgb : (H, W, 3) uint8
            The RGB image.

        Returns
        -------
        PatchFeatures
            Six heads' attention rows and keys on the 14-pixel patch grid.
        """
        k = self.patch_size
        cues = patch_cues(as_rgb_image(rgb, "rgb"), k)
        grid = next(iter(cues.values())).shape[:2]
        n_p = grid[0] * grid[1]
        d = 1 + max(c.shape[-1] for c in cues.values())
        keys = np.zeros((len(HEAD_NAMES), n_p, d))
        attention = np.zeros((len(HEAD_NAMES), n_p))
        far = None if self.rarity_radius is None else far_pairs(grid, self.rarity_radius)
        for i, head in enumerate(HEAD_NAMES):
            f = cues[head].reshape(n_p, -1).astype(np.float64)
            layout = head == LAYOUT_HEAD
            if self.detrend and not layout:   # the layout head *is* the large-scale field
                f = f - robust_trend(f, grid)
            z = robust_z(f, core_share=self.core_share)
            dim = f.shape[1]
            if self.common_share is not None and not layout:
                z = z * rarity_gain(z / np.sqrt(dim), BANDWIDTH, self.common_share, far)[:, None]
            u = (self.layout_gain if layout else 1.0) * z / (SPREAD * np.sqrt(dim))
            keys[i, :, 0] = 1.0
            keys[i, :, 1:1 + dim] = u / np.maximum(1.0, np.linalg.norm(u, axis=1, keepdims=True) / KEY_BOUND)
            distinct = np.log1p(np.sqrt((z ** 2).mean(axis=1)))     # log(1 + RMS z-score)
            attention[i] = softmax(distinct / (LAYOUT_TEMPERATURE if layout else TEMPERATURE))
        return PatchFeatures(attention=attention, keys=keys, grid_shape=(int(grid[0]), int(grid[1])),
                             patch_size=k, padded_shape=(grid[0] * k, grid[1] * k),
                             head_names=list(HEAD_NAMES), attention_mass=np.ones(len(HEAD_NAMES)))
