"""DINOv3 (through ``timm``'s ``vit_*_patch16_dinov3*``) as ZISVFM's stage-2 patch descriptor (Sec. III-D).

:class:`DinoV3Descriptor` plays the role of :class:`~zisvfm_lite.models.dinov2.DinoV2Descriptor`
with the paper's mechanism unchanged: the **last** attention block's CLS-to-patch attention of
every head after the softmax, and the key vectors of the patch tokens per head, with the CLS
and the four register ("storage") tokens left out of both and each head's row renormalised
over the patches (``attention_mass`` keeps the share that fell on patches, as for DINOv2).

What differs from DINOv2, and how it is followed:

* **Patch size 16** (DINOv2: 14). The image is padded at the bottom and right to a multiple of
  16, and :class:`~zisvfm_lite.models.interfaces.PatchFeatures` carries ``patch_size=16``,
  which every later step (patch coverage, Eq. (5) maps, figures) reads.
* **Rotary position embeddings (RoPE)** instead of a learned position table: the model's own
  attention is read (timm's unfused path, captured after its softmax), so no resampling of
  positions is involved at any image size. The keys F of Eq. (3)-(5) are the patch keys as
  projected (after ``k_norm``) **before** the rotation: RoPE rotates each key by its patch's
  position, which would make the cosine similarity of Eq. (5) depend on where two patches sit
  rather than on what they show. The attention of Eq. (1) uses the rotated ones, as the model does.

The checkpoint layout of facebookresearch/dinov3 (``storage_tokens``, ``ls1.gamma``, ``qkv.bias``
with its k part masked, ``rope_embed.periods``, ``mask_token``) is mapped by timm's own
``timm.models.eva.checkpoint_filter_fn``.
"""
from __future__ import annotations

import numpy as np
import torch

from .checkpoints import load_checked_state_dict, checkpoint_spec, load_state_dict_file, resolve_checkpoint, \
    resolve_device
from .dinov2 import PaddedViTInput
from .interfaces import PatchFeatures
from .registry import DINOV3_VARIANTS

#: Embedding width -> DINOv3 variant (the official S, S+, B, L, H+ models).
_WIDTHS = {384: "dinov3_vits16 or dinov3_vits16plus", 768: "dinov3_vitb16", 1024: "dinov3_vitl16",
           1280: "dinov3_vith16plus"}


def create_dinov3_model(variant: str = "dinov3_vitb16", **overrides):
    """A randomly initialised timm DINOv3 ViT of ``variant``.

    Parameters
    ----------
    variant : str
        A key of ``DINOV3_VARIANTS`` (``"dinov3_vitb16"``...).
    **overrides
        ``timm.create_model`` arguments replacing the variant's own (``embed_dim``, ``depth``,
        ``num_heads``...), e.g. a tiny model of the same architecture.

    Returns
    -------
    timm.models.eva.Eva
        Built with ``dynamic_img_size=True`` (any padded image size) and no classifier head.

    Raises
    ------
    ValueError
        If ``variant`` is not a DINOv3 variant.
    """
    import timm

    if variant not in DINOV3_VARIANTS:
        raise ValueError(f"vit_model: expected a DINOv3 variant {sorted(DINOV3_VARIANTS)}, got {variant!r}")
    settings = dict(pretrained=False, num_classes=0, dynamic_img_size=True)
    settings.update(overrides)
    return timm.create_model(DINOV3_VARIANTS[variant], **settings)


def _check_eva(model):
    from timm.models.eva import Eva

    if not isinstance(model, Eva) or getattr(model, "rope", None) is None:
        raise ValueError(f"model: expected a timm DINOv3 ViT (timm.models.eva.Eva with RoPE), got "
                         f"{type(model).__name__}")
    return model


def load_dinov3_state_dict(model, state: dict, file_label: str = "state dict", expected: str = "DINOv3"):
    """Load an official DINOv3 checkpoint (facebookresearch/dinov3 layout, or timm's) into ``model``.

    Parameters
    ----------
    model : timm.models.eva.Eva
        The DINOv3 model to fill.
    state : dict
        The checkpoint's state dict; keys are mapped by ``timm.models.eva.checkpoint_filter_fn``.
    file_label : str
        The file's name, for messages.
    expected : str
        What the caller expects, for messages.

    Returns
    -------
    timm.models.eva.Eva
        ``model``, with the weights loaded (``strict=True``).

    Raises
    ------
    ValueError
        A checkpoint that does not fit (another variant, a DINOv2 file, a damaged
        one) raises a one-sentence ValueError; so does a ``model`` that is not a timm DINOv3 ViT.
    """
    from timm.models.eva import checkpoint_filter_fn

    _check_eva(model)
    weight = state.get("patch_embed.proj.weight")
    if weight is None:
        raise ValueError(f"{file_label} is not a DINOv3 checkpoint (no 'patch_embed.proj.weight'); expected {expected}")
    if tuple(weight.shape[-2:]) != tuple(model.patch_embed.patch_size) or weight.shape[0] != model.embed_dim:
        found = _WIDTHS.get(int(weight.shape[0]), f"a ViT of width {weight.shape[0]}")
        raise ValueError(f"{file_label} holds {found} weights with {tuple(weight.shape[-2:])} patches, not the "
                         f"expected {expected} (width {model.embed_dim}, patch {tuple(model.patch_embed.patch_size)})")
    return load_checked_state_dict(model, state, file_label, expected, convert=checkpoint_filter_fn)


def load_dinov3(variant: str = "dinov3_vitb16", checkpoint=None, device=None, cache_dir=None, **overrides):
    """Build the timm DINOv3 ``variant`` and load an official checkpoint into it.

    Parameters
    ----------
    variant : str
        A DINOv3 registry key (``"dinov3_vits16"``...).
    checkpoint : str or os.PathLike, optional
        A file (or a folder holding the official file name); default: the cache. The
        official files are gated (see :mod:`.registry`): download them yourself.
    device : str or torch.device, optional
        Where the model goes (CUDA when present).
    cache_dir : str or os.PathLike, optional
        The cache folder to search instead of the default ones.
    **overrides
        ``timm.create_model`` arguments (tests: a tiny model of the same architecture).

    Returns
    -------
    timm.models.eva.Eva
        The model in eval mode (``weights_only=True`` loading).

    Raises
    ------
    FileNotFoundError
        If the checkpoint is nowhere (the message says how to obtain it).
    ValueError
        If ``variant`` is not a DINOv3 variant, or the file is damaged or does not fit it.
    """
    spec = checkpoint_spec("vit", variant)
    if variant not in DINOV3_VARIANTS:
        raise ValueError(f"vit_model: expected a DINOv3 variant {sorted(DINOV3_VARIANTS)}, got {variant!r}")
    path = resolve_checkpoint("vit", variant, checkpoint, cache_dir)
    state = load_state_dict_file(path, spec.label, spec.fetch_command(cache_dir))
    model = create_dinov3_model(variant, **overrides)
    load_dinov3_state_dict(model, state.get("model", state), path.name, spec.label)
    return model.to(resolve_device(device)).eval()


def cls_patch_attention_from_probs(probs: torch.Tensor, keys: torch.Tensor, num_prefix_tokens: int):
    """CLS-to-patch attention and patch keys from a block's softmax and keys (Sec. III-D, a_i and F).

    Parameters
    ----------
    probs : torch.Tensor
        (1, N_h, N, N), the block's attention after the softmax, tokens ordered
        [CLS, registers..., patches...].
    keys : torch.Tensor
        (1, N_h, N, d), the keys per head.
    num_prefix_tokens : int
        How many CLS/register tokens lead the sequence.

    Returns
    -------
    tuple of torch.Tensor
        ``attention`` (N_h, N_p), the CLS row over the patches renormalised to sum to one;
        ``keys`` (N_h, N_p, d) of the patches; ``attention_mass`` (N_h,), the share of each
        head's CLS attention that fell on patches (``attention * mass`` is the raw row).
    """
    row = probs[0, :, 0, num_prefix_tokens:].float()
    mass = row.sum(dim=-1)
    return row / mass[:, None], keys[0, :, num_prefix_tokens:].float(), mass


class DinoV3Descriptor(PaddedViTInput):
    """Stage 2: last-block CLS attention and patch keys of a timm DINOv3 ViT on RGB.

    The image is ImageNet-normalised and zero-padded (the ImageNet mean colour) at the bottom
    and right to a multiple of the patch size K = 16, so patch (r, c) covers pixels
    [r*K:(r+1)*K, c*K:(c+1)*K] and N_p = ceil(H/16) * ceil(W/16) (480 x 640: 30 x 40).

    Parameters
    ----------
    model : timm.models.eva.Eva
        A timm DINOv3 ViT (RoPE, a CLS token, square patches, built with
        ``dynamic_img_size=True``), e.g. from :func:`load_dinov3`.
    device : str or torch.device, optional
        Where the model runs; None: CUDA when present, else the CPU.
    name : str, optional
        The name in printouts; default: the architecture, heads and registers.

    Raises
    ------
    ValueError
        If ``model`` is not such a ViT.
    """

    is_standin = False

    def __init__(self, model, device=None, name: str | None = None):
        _check_eva(model)
        if getattr(model, "cls_token", None) is None:
            raise ValueError("model: expected a ViT with a CLS token (DINOv3), this one has none")
        attn = model.blocks[-1].attn
        if not hasattr(attn, "k_norm") or not hasattr(attn, "attn_drop") or not hasattr(attn, "fused_attn"):
            raise ValueError("model: expected the last block to be timm's EvaAttention (k_norm, attn_drop)")
        patch = tuple(model.patch_embed.patch_size)
        if patch[0] != patch[1]:
            raise ValueError(f"model: expected square patches, got {patch}")
        if not model.dynamic_img_size:
            raise ValueError("model: expected a model built with dynamic_img_size=True (any padded image size)")
        arch = self._bind(model, attn, device)
        registers = self.num_prefix_tokens - 1
        self.name = name or f"DINOv3 {arch} ({self.num_heads} heads, {registers} registers, last block)"

    def _last_block_attention(self, x: torch.Tensor):
        """Run the model; return the last block's softmax (1, N_h, N, N) and pre-RoPE keys (1, N_h, N, d).

        timm's fused attention never forms the matrix, so the last block runs its own unfused
        branch for this call (same arithmetic); hooks on its ``attn_drop`` (identity in eval,
        it receives the softmax) and ``k_norm`` (the keys before RoPE) read both.
        """
        attn = self.model.blocks[-1].attn
        captured = {}
        hooks = [attn.attn_drop.register_forward_hook(lambda m, a, out: captured.__setitem__("probs", out)),
                 attn.k_norm.register_forward_hook(lambda m, a, out: captured.__setitem__("keys", out))]
        fused, attn.fused_attn = attn.fused_attn, False
        try:
            with torch.inference_mode():
                self.model.forward_features(x)
        finally:
            attn.fused_attn = fused
            for hook in hooks:
                hook.remove()
        return captured["probs"], captured["keys"]

    def describe(self, rgb: np.ndarray) -> PatchFeatures:
        """Per-head CLS-to-patch attention and patch keys of the last block for ``rgb`` (H, W, 3) uint8.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image; it is padded at the bottom and right to a multiple of 16.

        Returns
        -------
        PatchFeatures
            ``attention`` (N_h, N_p) float64, each row renormalised over the patches; ``keys``
            (N_h, N_p, d) float32, before RoPE; the patch grid, ``patch_size`` (16),
            ``padded_shape`` and ``attention_mass`` (N_h,) float64.

        Raises
        ------
        ValueError
            If ``rgb`` is not an (H, W, 3) uint8 image.
        """
        x = self.preprocess(rgb)
        padded = tuple(x.shape[-2:])
        probs, keys = self._last_block_attention(x)
        attention, patch_keys, mass = cls_patch_attention_from_probs(probs, keys, self.num_prefix_tokens)
        k = self.patch_size
        return PatchFeatures(attention=attention.cpu().numpy().astype(np.float64),
                             keys=patch_keys.cpu().numpy().astype(np.float32),
                             grid_shape=(padded[0] // k, padded[1] // k), patch_size=k, padded_shape=padded,
                             attention_mass=mass.cpu().numpy().astype(np.float64))
