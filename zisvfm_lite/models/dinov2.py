"""DINOv2 (through ``timm``) as ZISVFM's stage-2 patch descriptor (Sec. III-D).

:class:`DinoV2Descriptor` runs a timm DINOv2 ViT on the RGB image and reads its **last**
attention block: the CLS-to-patch attention of every head after the softmax, and the key
vectors of the patch tokens per head. The CLS and register tokens (timm's
``num_prefix_tokens``) are left out of both.

The query/key/value projections are captured by a forward hook on
``blocks[-1].attn.qkv`` and the attention is recomputed from them here
(``softmax(q k^T * scale)``), because timm's fused ``scaled_dot_product_attention`` never
materialises the attention matrix.

Position embeddings: the checkpoints hold a 37 x 37 table (518 px). For any other patch
grid the descriptor resamples it itself, as ``interpolate_pos_encoding`` of
facebookresearch/dinov2 (``dinov2/models/vision_transformer.py``) does, instead of timm's
own resampling (:data:`POS_EMBED_INTERPOLATIONS`). The paper does not say how, so the
authors' released code decides the default:

* ``"released"`` (default): the authors' own ViT (Yinmlmaoliang/zisvfm ``model/dinov2.py``),
  which resamples every variant, registers or not, the original way: bicubic without
  anti-aliasing, ``scale_factor = (grid + 0.1) / 37``.
* ``"official"``: the official hub model of the variant. The hub builds the models without
  registers as above (``interpolate_antialias=False, interpolate_offset=0.1``) and the
  ``*_reg`` models with ``interpolate_antialias=True, interpolate_offset=0.0`` (bicubic,
  anti-aliased, to the grid size) (``dinov2/hub/backbones.py``). For ViT-B/14 with registers
  (the paper's model) the two differ: about 3 % in the last block's keys at 480 x 640.
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from ..config import DINOV2_INTERPOLATIONS as POS_EMBED_INTERPOLATIONS  # one home: PipelineConfig's choices
from ..validation import as_rgb_image
from ..validation import check_choice
from .checkpoints import DINOV2_VARIANTS, load_checked_state_dict, load_official, resolve_device
from .interfaces import PatchFeatures

#: The official DINOv2 weights are trained at 518 px (a 37 x 37 patch grid); models are built
#: at that size so an official ``pos_embed`` loads without resampling, and with
#: ``dynamic_img_size=True`` so timm resamples it to each image's grid at run time.
DINOV2_PRETRAIN_SIZE = 518


def _dinov2_signature(state: dict) -> str:
    """Embedding width and registers of an official or timm-layout DINOv2 state dict."""
    registers = "register_tokens" in state or "reg_token" in state
    return f"width {state['patch_embed.proj.weight'].shape[0]}{' with registers' if registers else ''}"


_WIDTHS = {"vits14": 384, "vitb14": 768, "vitl14": 1024, "vitg14": 1536}
#: What :func:`~zisvfm_lite.models.checkpoints.check_fits` reads of a DINOv2 file: key, signature, variants.
_FIT = ("patch_embed.proj.weight", _dinov2_signature,
        {v: f"width {_WIDTHS[v[:6]]}{' with registers' if v.endswith('_reg') else ''}" for v in DINOV2_VARIANTS})

#: (antialias, interpolate_offset) of ``interpolate_pos_encoding`` in the official hub models,
#: keyed by "the variant has registers" (facebookresearch/dinov2 ``dinov2/hub/backbones.py``).
OFFICIAL_INTERPOLATION = {False: (False, 0.1), True: (True, 0.0)}

#: The same for the authors' released ViT (Yinmlmaoliang/zisvfm ``model/dinov2.py``): every
#: variant, with or without registers, resampled without anti-aliasing and with offset 0.1.
RELEASED_INTERPOLATION = (False, 0.1)


def create_dinov2_model(variant: str = "vitb14_reg", **overrides):
    """A randomly initialised timm DINOv2 ViT of ``variant`` (see ``DINOV2_VARIANTS``).

    The model is built at 518 px with ``dynamic_img_size=True``.

    Parameters
    ----------
    variant : str, default "vitb14_reg"
        A key of ``DINOV2_VARIANTS``.
    **overrides
        Keyword arguments for ``timm.create_model`` that replace the variant's own
        (``embed_dim``, ``depth``, ``num_heads``...), e.g. a tiny model of the same architecture
        for tests.

    Returns
    -------
    timm.models.vision_transformer.VisionTransformer
        The model (random weights, no classifier head).

    Raises
    ------
    ValueError
        If ``variant`` is unknown.
    """
    import timm

    settings = dict(pretrained=False, num_classes=0, img_size=DINOV2_PRETRAIN_SIZE, dynamic_img_size=True)
    return timm.create_model(DINOV2_VARIANTS[check_choice(variant, "vit_model", DINOV2_VARIANTS)],
                             **{**settings, **overrides})


def interpolate_pos_embed(grid_pos: torch.Tensor, grid_shape: tuple[int, int], antialias: bool,
                          offset: float) -> torch.Tensor:
    """DINOv2's ``interpolate_pos_encoding`` for the patch positions (CLS entry excluded).

    Parameters
    ----------
    grid_pos : torch.Tensor
        (1, M * M, C), the position embeddings of an M x M patch grid (M = 37 in the
        official checkpoints).
    grid_shape : tuple of int
        (h, w), the patch grid of the image.
    antialias : bool
        ``interpolate_antialias`` of the official model.
    offset : float
        ``interpolate_offset``: when non-zero the table is resampled bicubically with
        ``scale_factor = ((h + offset) / M, (w + offset) / M)``, which PyTorch also uses
        for the sampling positions (so the result differs from resampling to (h, w));
        when 0, to the size (h, w).

    Returns
    -------
    torch.Tensor
        (1, h * w, C), in ``grid_pos``'s dtype (resampled in float32). The table itself is
        returned at its own size (h = w = M), as the official code does.
    """
    _, n_pos, dim = grid_pos.shape
    side = math.isqrt(n_pos)
    if side * side != n_pos:
        raise ValueError(f"grid_pos: expected the positions of a square grid, got {n_pos} positions")
    h, w = (int(v) for v in grid_shape)
    if (h, w) == (side, side):
        return grid_pos
    table = grid_pos.float().reshape(1, side, side, dim).permute(0, 3, 1, 2)
    size = {"scale_factor": (float(h + offset) / side, float(w + offset) / side)} if offset else {"size": (h, w)}
    out = F.interpolate(table, mode="bicubic", antialias=bool(antialias), **size)
    return out.permute(0, 2, 3, 1).reshape(1, h * w, dim).to(grid_pos.dtype)


def load_dinov2_state_dict(model, state: dict, file_label: str = "state dict", expected: str | None = None):
    """Load a DINOv2 state dict into a timm ViT.

    Accepts the official hub layout (``cls_token``, ``pos_embed`` with a CLS entry,
    ``register_tokens``, ``mask_token``, ``blocks.N.ls1.gamma``...) and timm's own layout.
    The mapping is timm's ``checkpoint_filter_fn`` (register_tokens -> ``reg_token``, the
    CLS position folded into ``cls_token`` for ``no_embed_class`` models, ``mask_token``
    dropped, ``pos_embed`` resampled if the grid differs). A checkpoint of another variant
    raises a one-sentence ValueError.

    Parameters
    ----------
    model : timm.models.vision_transformer.VisionTransformer
        The ViT to load into (e.g. from :func:`create_dinov2_model`).
    state : dict
        The state dict (parameter name -> tensor), official or timm layout.
    file_label : str, default "state dict"
        How the error names the source (e.g. the file name).
    expected : str, optional
        The variant the error names (default: derived from ``model``'s width and registers).

    Returns
    -------
    timm.models.vision_transformer.VisionTransformer
        ``model`` itself, with the weights loaded (``strict=True``).

    Raises
    ------
    ValueError
        If ``state`` is not a DINOv2 state dict, is of another variant, or does not fit ``model``.
    """
    from timm.models.vision_transformer import checkpoint_filter_fn

    return load_checked_state_dict(model, state, _FIT, "DINOv2", file_label, expected, convert=checkpoint_filter_fn)


def load_dinov2(variant: str = "vitb14_reg", checkpoint=None, device=None, cache_dir=None):
    """Build the timm DINOv2 ``variant`` and load the official hub checkpoint into it.

    Parameters
    ----------
    variant : str, default "vitb14_reg"
        A key of ``DINOV2_VARIANTS``.
    checkpoint : str or pathlib.Path, optional
        A file (or a folder holding the official file name); default: the cache.
    device : str or torch.device, optional
        Where the model goes (default: CUDA when present, else the CPU).
    cache_dir : str or pathlib.Path, optional
        The checkpoint cache to look in (default: the kit's).

    Returns
    -------
    timm.models.vision_transformer.VisionTransformer
        The model in eval mode on ``device``.

    Raises
    ------
    ValueError
        If the file holds another variant or is damaged.
    FileNotFoundError
        If no checkpoint is found.
    """
    from timm.models.vision_transformer import checkpoint_filter_fn

    return load_official("vit", check_choice(variant, "vit_model", DINOV2_VARIANTS),
                         lambda: create_dinov2_model(variant), _FIT, checkpoint, cache_dir, device,
                         checkpoint_filter_fn)


def cls_patch_attention(qkv: torch.Tensor, num_heads: int, scale: float, num_prefix_tokens: int,
                        q_norm=None, k_norm=None):
    """CLS-to-patch attention and patch keys of one attention block (Sec. III-D, the a_i and F).

    Computes ``softmax(q k^T * scale)`` for the CLS query only (the CLS row of the full
    attention matrix; the other rows are not needed), drops the ``num_prefix_tokens``
    CLS/register columns and renormalises each head's row over the patches.

    Parameters
    ----------
    qkv : torch.Tensor, shape (1, N, 3 * N_h * d)
        The output of the block's ``qkv`` projection for N tokens ordered
        [CLS, registers..., patches...].
    num_heads : int
        N_h.
    scale : float
        The attention scale (``d ** -0.5`` in DINOv2).
    num_prefix_tokens : int
        Number of CLS and register tokens in front of the patches.
    q_norm, k_norm : callable, optional
        The block's query / key normalisation, applied per head when given.

    Returns
    -------
    attention : torch.Tensor of float32, shape (N_h, N_p)
        Each head's CLS-to-patch attention, renormalised to sum to one.
    keys : torch.Tensor of float32, shape (N_h, N_p, d)
        The patch tokens' keys per head.
    attention_mass : torch.Tensor of float32, shape (N_h,)
        The share of each head's CLS attention that fell on patches, so
        ``attention * attention_mass[:, None]`` is the raw softmax row that Eq. (3) uses.
    """
    _, n_tokens, width = qkv.shape
    q, k, _ = qkv.reshape(1, n_tokens, 3, num_heads, width // (3 * num_heads)).permute(2, 0, 3, 1, 4).unbind(0)
    q, k = (q if q_norm is None else q_norm(q))[0].float(), (k if k_norm is None else k_norm(k))[0].float()
    cls_row = torch.einsum("hd,hnd->hn", q[:, 0] * scale, k).softmax(dim=-1)  # the CLS row of each head's matrix
    return patch_attention(cls_row, k, num_prefix_tokens)


def patch_attention(cls_row: torch.Tensor, keys: torch.Tensor, num_prefix_tokens: int):
    """CLS-to-patch attention and patch keys from the CLS row of the softmax (Sec. III-D, the a_i and F).

    Parameters
    ----------
    cls_row : torch.Tensor of float32, shape (N_h, N)
        The CLS row of each head's attention matrix after the softmax, tokens ordered
        [CLS, registers..., patches...].
    keys : torch.Tensor of float32, shape (N_h, N, d)
        The keys per head.
    num_prefix_tokens : int
        How many CLS/register tokens lead the sequence.

    Returns
    -------
    attention : torch.Tensor of float32, shape (N_h, N_p)
        Each head's CLS-to-patch attention, renormalised to sum to one.
    keys : torch.Tensor of float32, shape (N_h, N_p, d)
        The patch tokens' keys per head.
    attention_mass : torch.Tensor of float32, shape (N_h,)
        The share of each head's CLS attention that fell on patches (``attention * mass`` is the raw row).
    """
    patches = cls_row[:, num_prefix_tokens:]
    mass = patches.sum(dim=-1)
    return patches / mass[:, None], keys[:, num_prefix_tokens:], mass


class PaddedViTInput:
    """The input side shared by the ViT descriptors (DINOv2, DINOv3): ImageNet normalisation and
    zero padding at the bottom and right to a multiple of ``self.patch_size``. Needs ``patch_size``,
    ``device`` and the ``_mean`` / ``_std`` tensors (3, 1, 1) on the instance (:meth:`_bind`)."""

    def _bind(self, model, attn, device) -> str:
        """Move ``model`` to ``device`` in eval mode and record what the descriptor reads from it
        (patch size, heads of the last block ``attn``, prefix tokens); returns its architecture name."""
        from timm.data import IMAGENET_DEFAULT_MEAN, IMAGENET_DEFAULT_STD

        self.device = resolve_device(device)
        self.model = model.to(self.device).eval()
        self.patch_size = int(model.patch_embed.patch_size[0])
        self.num_heads = int(attn.num_heads)
        self.num_prefix_tokens = int(model.num_prefix_tokens)
        self._mean = torch.tensor(IMAGENET_DEFAULT_MEAN, device=self.device).view(3, 1, 1)
        self._std = torch.tensor(IMAGENET_DEFAULT_STD, device=self.device).view(3, 1, 1)
        return (getattr(model, "pretrained_cfg", None) or {}).get("architecture") or type(model).__name__

    def preprocess(self, rgb: np.ndarray) -> torch.Tensor:
        """(1, 3, H_pad, W_pad) float tensor: ImageNet-normalised RGB, zero-padded bottom/right.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image.

        Returns
        -------
        torch.Tensor of float32, shape (1, 3, H_pad, W_pad)
            On the descriptor's device; the padding is 0 after normalisation (the ImageNet mean colour).
        """
        image = as_rgb_image(rgb, "rgb")
        height, width = image.shape[:2]
        x = torch.from_numpy(np.ascontiguousarray(image)).to(self.device).permute(2, 0, 1).float() / 255.0
        x = (x - self._mean) / self._std
        return F.pad(x, (0, -width % self.patch_size, 0, -height % self.patch_size), value=0.0)[None]

    def _capture(self, x: torch.Tensor, **modules) -> dict:
        """Run the model up to its last block on ``x``; return each named module's output (forward hooks)."""
        captured = {}
        hooks = [module.register_forward_hook(lambda _m, _a, out, key=key: captured.__setitem__(key, out))
                 for key, module in modules.items()]
        try:
            self._run_blocks(x)
        finally:
            for hook in hooks:
                hook.remove()
        return captured

    def _features(self, x: torch.Tensor, attention, keys, mass) -> PatchFeatures:
        """The descriptor's output for the padded input ``x`` (float64 attention and mass, float32 keys)."""
        padded, k = tuple(x.shape[-2:]), self.patch_size
        return PatchFeatures(attention=attention.cpu().numpy().astype(np.float64),
                             keys=keys.cpu().numpy().astype(np.float32), grid_shape=(padded[0] // k, padded[1] // k),
                             patch_size=k, padded_shape=padded, attention_mass=mass.cpu().numpy().astype(np.float64))


class DinoV2Descriptor(PaddedViTInput):
    """Stage 2: last-block CLS attention and patch keys of a timm DINOv2 ViT on RGB.

    The image is normalised with the ImageNet mean/std and **padded at the bottom and right**
    to a multiple of the patch size K = 14 (with zeros after normalisation, i.e. the ImageNet
    mean colour, as the authors' code does), so patch (r, c) covers pixels
    [r*K:(r+1)*K, c*K:(c+1)*K] of the original image and N_p = ceil(H/14) * ceil(W/14).
    The model must accept that size: models from :func:`create_dinov2_model` /
    :func:`load_dinov2` are built with ``dynamic_img_size=True``.

    pos_embed_interpolation: how the position table is resampled to the image's patch grid,
    one of :data:`POS_EMBED_INTERPOLATIONS` (module docstring); ``"released"`` (default) gives
    the authors' released model's tokens, ``"official"`` the official hub model's. A model built
    for one fixed size is never resampled.
    """

    is_standin = False

    def __init__(self, model, device=None, name: str | None = None, pos_embed_interpolation: str = "released"):
        from timm.models.vision_transformer import VisionTransformer

        if not isinstance(model, VisionTransformer):
            raise ValueError(f"model: expected a timm VisionTransformer (DINOv2), got {type(model).__name__}")
        if getattr(model, "cls_token", None) is None:
            raise ValueError("model: expected a ViT with a CLS token (DINOv2), this one has none")
        if getattr(model, "pos_embed", None) is None:
            raise ValueError("model: expected a ViT with absolute position embeddings ('pos_embed'), as DINOv2")
        self.pos_embed_interpolation = check_choice(pos_embed_interpolation, "pos_embed_interpolation",
                                                    POS_EMBED_INTERPOLATIONS)
        arch = self._bind(model, model.blocks[-1].attn, device)
        self.name = name or (f"DINOv2 {arch} ({self.num_heads} heads, "
                             f"{getattr(model, 'num_reg_tokens', 0)} registers, last block)")

    def interpolation_settings(self) -> tuple[bool, float]:
        """(antialias, offset) of the chosen resampling.

        Returns
        -------
        tuple of (bool, float)
            What :func:`interpolate_pos_embed` is called with.
        """
        if self.pos_embed_interpolation == "released":
            return RELEASED_INTERPOLATION
        return OFFICIAL_INTERPOLATION[getattr(self.model, "num_reg_tokens", 0) > 0]

    def _embed(self, x: torch.Tensor) -> torch.Tensor:
        """Patch tokens plus position embeddings, then the CLS and register tokens in front.

        The steps of timm's ``VisionTransformer._pos_embed`` with the position table
        resampled by :func:`interpolate_pos_embed` (the official order: the CLS token and
        patches get positions, registers none; timm folds the CLS position into
        ``cls_token`` for register models, which is the same sum).
        """
        m = self.model
        tokens = m.patch_embed(x)  # (B, h, w, C): dynamic_img_size models emit NHWC
        batch, h, w, dim = tokens.shape
        n_pos_prefix = 0 if m.no_embed_class else m.num_prefix_tokens
        grid_pos = interpolate_pos_embed(m.pos_embed[:, n_pos_prefix:], (h, w), *self.interpolation_settings())
        tokens = tokens.reshape(batch, h * w, dim) + grid_pos
        prefix = [t.expand(batch, -1, -1) for t in (m.cls_token, getattr(m, "reg_token", None)) if t is not None]
        prefix = torch.cat(prefix, dim=1)
        if n_pos_prefix:
            prefix = prefix + m.pos_embed[:, :n_pos_prefix]
        return m.pos_drop(torch.cat([prefix, tokens], dim=1))

    def _run_blocks(self, x: torch.Tensor) -> None:
        """The forward pass up to the last block (its qkv is captured by the hook)."""
        m = self.model
        if not m.dynamic_img_size:
            m.forward_features(x)
            return
        m.blocks(m.norm_pre(m.patch_drop(self._embed(x))))

    @torch.inference_mode()
    def describe(self, rgb: np.ndarray) -> PatchFeatures:
        """Per-head CLS-to-patch attention and patch keys of the last block for ``rgb`` (H, W, 3) uint8.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image.

        Returns
        -------
        PatchFeatures
            ``attention`` (float64), ``keys`` (float32) and ``attention_mass`` on the padded patch
            grid of side ``patch_size``.

        Raises
        ------
        ValueError
            If the model is built for a fixed input size other than the padded image's.
        """
        x = self.preprocess(rgb)
        padded = tuple(x.shape[-2:])
        if not self.model.dynamic_img_size and tuple(self.model.patch_embed.img_size) != padded:
            raise ValueError(f"model: built for {tuple(self.model.patch_embed.img_size)} px input, the padded "
                             f"image is {padded}; build it with timm.create_model(..., dynamic_img_size=True)")
        attn = self.model.blocks[-1].attn
        qkv = self._capture(x, qkv=attn.qkv)["qkv"]
        return self._features(x, *cls_patch_attention(qkv, self.num_heads, float(attn.scale), self.num_prefix_tokens,
                                                      attn.q_norm, attn.k_norm))
