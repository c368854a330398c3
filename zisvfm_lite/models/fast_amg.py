"""Stage 1 without segment-anything's Python-side costs, same records bit for bit.

:class:`FastAutomaticMaskGenerator` is a drop-in for ``segment_anything.SamAutomaticMaskGenerator``
(Sec. III-C-2 of the paper runs it on the colorized depth with a 32 x 32 point grid).
``generate`` returns the official generator's records exactly: the same masks bit for bit, in
the same order, with the same ``predicted_iou``, ``stability_score``, ``bbox``, ``area``,
``point_coords`` and ``crop_box``, for any crop layers and ``min_mask_region_area``.

What the official code spends its time on, and what this one does instead:

* ``MaskData.cat`` deep-copies the run-length lists of every batch (segment-anything issue
  #573) and every surviving mask is RLE-encoded per batch (``mask_to_rle_pytorch``). Here
  survivors are kept bit-packed (8 pixels a byte, row by row), concatenated once per crop, and
  records carry (H, W) bool masks (``output_mode="binary_mask"``, the only mode stage 1 uses).
* ``predict_torch`` upsamples every candidate (points_per_batch x 3 masks) to 1024 x 1024, then
  crops and resizes to the frame, in one go (805 MB per batch of 64 points). Here the
  predicted-IoU filter runs on the low-resolution output first; the survivors are upsampled
  three at a time, the first resize computing only the rows and columns the crop keeps.
* Stability score, threshold and boxes: the same integers (pixel counts, first and last set
  row and column) from numpy comparisons and the packed bytes, several times faster than
  torch's comparisons on the CPU; the float32 division is the official one.

Exactness rests on calling the same library code on the same inputs: the prompt encoder and
mask decoder with the official batches of ``points_per_batch`` prompts (batch composition can
change float results, so the batches are neither merged nor split), PyTorch's bilinear kernel at
the official scales on the official layout (:func:`upsample_logits`), exact integer counts, and
segment-anything's ``is_box_near_crop_edge`` / ``remove_small_regions`` plus torchvision's
``batched_nms`` on the same boxes and scores in the same order, so ties in NMS are broken as the
official code breaks them. What remains is the model: with SAM's 256-wide mask decoder on a
CPU the decoder is about nine tenths of the time, and bounds the speed-up.

Peak memory, beyond the model, the image embedding and the mask decoder's own activations for
one batch (the same as the official code's): the decoder's output (``points_per_batch x 4``
logits of 256 x 256 float32, 67 MB for 64 points), one upsampling chunk (``mask_batch`` masks of
``input_h x input_w + H x W`` float32: 4.4 MB per mask at 640 x 480, 13 MB for the CPU's 3),
and, at full resolution, only the masks of the proposals that passed the thresholds (predicted
IoU, stability, crop edge; in the batch being processed, also those the crop-edge filter is about
to drop): bit-packed, ``H x ceil(W / 8)`` bytes each (38 kB at 640 x 480), for the current crop's
proposals plus the NMS survivors of earlier crops. The returned records then
hold one (H, W) bool mask per output proposal. The official generator holds every candidate of
a batch at 1024 x 1024 float32 and Python lists of run lengths for every proposal that passed
the thresholds. With SAM's real decoder the decoder's activations (about 1.8 GiB for 64 prompts)
set the peak of both (the whole process's peak resident memory at 16 x 16 points, 640 x 480:
2,718 MiB with this generator, 2,894 MiB with the official one).
"""
from __future__ import annotations

import math
import time

import numpy as np
import torch
import torch.nn.functional as F
from segment_anything import SamAutomaticMaskGenerator
from segment_anything.utils.amg import (batch_iterator, batched_mask_to_box, calculate_stability_score,
                                        generate_crop_boxes, is_box_near_crop_edge, remove_small_regions)
from torchvision.ops.boxes import batched_nms, box_area

from ..validation import as_rgb_image, check_int

_BIT_WEIGHTS = (128, 64, 32, 16, 8, 4, 2, 1)  # np.packbits' big-endian bit order


# ----------------------------------------------------------------------------- helpers

def _pack_on_device(masks: torch.Tensor) -> torch.Tensor:
    """``np.packbits(masks, axis=-1)`` of (n, h, w) bool masks with torch operations (for GPUs; the same bytes:
    first pixel of a byte in its highest bit, each row padded to whole bytes)."""
    pad = (-masks.shape[-1]) % 8
    if pad:
        masks = torch.cat([masks, masks.new_zeros(*masks.shape[:-1], pad)], dim=-1)
    weights = torch.tensor(_BIT_WEIGHTS, dtype=torch.uint8, device=masks.device)
    grouped = masks.reshape(*masks.shape[:-1], -1, 8).to(torch.uint8)
    return (grouped * weights).sum(-1, dtype=torch.uint8)


def unpack_mask(packed: torch.Tensor, shape: tuple[int, int]) -> np.ndarray:
    """One row-packed mask (``np.packbits(mask, axis=-1)``) back to an (h, w) bool array.

    Parameters
    ----------
    packed : torch.Tensor
        ``(h, ceil(w / 8))`` uint8, on the CPU.
    shape : tuple of int
        ``(h, w)``.

    Returns
    -------
    numpy.ndarray
        ``(h, w)`` bool.
    """
    return np.unpackbits(packed.numpy(), axis=-1, count=shape[1]).reshape(shape).view(bool)


def upsampled_rows(low_res_size: int, img_size: int, input_h: int) -> int:
    """Rows of the low-resolution logits that the first rows ``input_h`` of the upsample read.

    ``F.interpolate(..., align_corners=False)`` reads, for output row ``y``, input rows
    ``floor(s)`` and ``floor(s) + 1`` with ``s = (y + 0.5) * low_res_size / img_size - 0.5``;
    upsampling only the first ``r`` input rows, at the same scale (so with the same weights),
    reads the same rows as long as the clamp at the last input row does not bite:
    ``r >= floor(s_max) + 2``. The same holds for columns.

    Parameters
    ----------
    low_res_size, img_size : int
        The decoder's output size (256) and the model's input size (1024).
    input_h : int
        Output rows (or columns) kept.

    Returns
    -------
    int
        The rows needed; ``low_res_size`` when nothing can be skipped (or the sizes are not an
        integer ratio).
    """
    if img_size % low_res_size:
        return low_res_size
    factor = img_size // low_res_size
    last = max((input_h - 0.5) / factor - 0.5, 0.0)
    return min(low_res_size, int(math.floor(last)) + 2)


def upsample_logits(low_res: torch.Tensor, img_size: int, input_size: tuple[int, int],
                    original_size: tuple[int, int]) -> torch.Tensor:
    """``Sam.postprocess_masks`` for ``(n, L, L)`` low-resolution logits, bit for bit; ``(n, H, W)``.

    The masks are grouped three to an image, ``(ceil(n / 3), 3, L, L)`` (the last group padded
    with copies of the first mask), the layout of the decoder's multimask output that the
    official code upsamples: PyTorch's bilinear kernel rounds differently for other layouts when
    it runs on one thread (e.g. ``(1, n, L, L)``), so this layout is what keeps the result equal
    at every thread count. The first upsample computes only the ``input_size`` rows and columns
    that the official code keeps after it (from the low-resolution rows and columns they read,
    :func:`upsampled_rows`), at the official scale (``img_size / L``, passed explicitly so that
    the shorter input does not change the weights), straight into a contiguous tensor.

    Parameters
    ----------
    low_res : torch.Tensor
        ``(n, L, L)`` float logits.
    img_size : int
        The model's input size (``Sam.image_encoder.img_size``).
    input_size, original_size : tuple of int
        The resized image's size before padding, and the frame's (or crop's) size.

    Returns
    -------
    torch.Tensor
        ``(n, H, W)`` float logits at ``original_size``.
    """
    n, low_res_size = low_res.shape[0], low_res.shape[-2]
    if n == 0:
        return low_res.new_zeros((0, *original_size))
    groups = -(-n // 3)
    if 3 * groups > n:
        low_res = torch.cat([low_res, low_res[:1].expand(3 * groups - n, -1, -1)])
    stack = low_res.reshape(groups, 3, low_res_size, low_res.shape[-1])
    if img_size % low_res_size == 0 and low_res.shape[-1] == low_res_size:
        rows, cols = (upsampled_rows(low_res_size, img_size, size) for size in input_size)
        factor = float(img_size // low_res_size)
        up = torch.ops.aten.upsample_bilinear2d.default(stack[..., :rows, :cols], list(input_size), False,
                                                        factor, factor)
    else:
        up = F.interpolate(stack, (img_size, img_size), mode="bilinear", align_corners=False)
        up = up[..., : input_size[0], : input_size[1]]
    up = F.interpolate(up, original_size, mode="bilinear", align_corners=False)
    return up.flatten(0, 1)[:n]


def stability_scores(logits: torch.Tensor, mask_threshold: float, offset: float) -> torch.Tensor:
    """``calculate_stability_score`` of segment-anything, the same float32 values, faster on the CPU.

    The score is ``count(logits > t + offset) / count(logits > t - offset)``: the counts are
    integers (exact however they are summed) and the division is the official one (int32 by
    int32 in torch). On the CPU numpy compares (against the thresholds cast to float32, as
    torch casts a Python scalar) and counts, several times faster than torch's comparison.

    Parameters
    ----------
    logits : torch.Tensor
        ``(n, H, W)`` float32.
    mask_threshold, offset : float
        ``Sam.mask_threshold`` and ``stability_score_offset``.

    Returns
    -------
    torch.Tensor
        ``(n,)`` float32, on ``logits``' device.
    """
    if logits.device.type != "cpu" or logits.dtype != torch.float32:
        return calculate_stability_score(logits, mask_threshold, offset)
    values = logits.numpy()
    counts = [[np.count_nonzero(mask > np.float32(mask_threshold + sign * offset)) for mask in values]
              for sign in (1, -1)]
    intersections, unions = (torch.tensor(c, dtype=torch.int32).reshape(len(values)) for c in counts)
    return intersections / unions


def masks_and_boxes(logits: torch.Tensor, mask_threshold: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Bit-packed masks ``logits > mask_threshold`` and their XYXY boxes (``batched_mask_to_box``'s).

    A box needs only which rows and which columns of the mask have a pixel set; both are read
    off the row-packed bytes (:func:`numpy.packbits` by rows: a row is set where one of its bytes is
    non-zero, a column where the OR of its byte over the rows has its bit set). Boxes are
    int64, ``[0, 0, 0, 0]`` for an empty mask, as the official helper gives.

    Parameters
    ----------
    logits : torch.Tensor
        ``(n, H, W)`` float logits (n >= 1).
    mask_threshold : float
        ``Sam.mask_threshold``.

    Returns
    -------
    tuple of torch.Tensor
        The packed masks ``(n, H, ceil(W / 8))`` uint8 (on the CPU) and the boxes ``(n, 4)``
        int64 (on ``logits``' device).
    """
    width = logits.shape[-1]
    if logits.device.type == "cpu" and logits.dtype == torch.float32:
        packed = np.packbits(logits.numpy() > np.float32(mask_threshold), axis=-1)
        rows = torch.from_numpy(packed.any(-1))
        cols = torch.from_numpy(np.unpackbits(np.bitwise_or.reduce(packed, axis=1), axis=-1, count=width).view(bool))
        return torch.from_numpy(packed), _boxes(rows, cols)
    masks = logits > mask_threshold
    return _pack_on_device(masks).cpu(), _boxes(masks.any(-1), masks.any(-2))


def _boxes(rows: torch.Tensor, cols: torch.Tensor) -> torch.Tensor:
    """XYXY int64 boxes from ``(n, H)`` / ``(n, W)`` occupancy; empty masks give zeros."""
    h, w = rows.shape[-1], cols.shape[-1]
    rows, cols = rows.to(torch.uint8), cols.to(torch.uint8)
    top, left = rows.argmax(-1), cols.argmax(-1)  # argmax: the first maximum
    bottom, right = h - 1 - rows.flip(-1).argmax(-1), w - 1 - cols.flip(-1).argmax(-1)
    boxes = torch.stack([left, top, right, bottom], dim=-1)
    return boxes * rows.amax(-1, keepdim=True).to(torch.int64)


class FastAutomaticMaskGenerator(SamAutomaticMaskGenerator):
    """``SamAutomaticMaskGenerator`` with the same arguments and the same records, faster (``generate`` replaced).

    Parameters
    ----------
    model : segment_anything.modeling.Sam
    mask_batch : int, optional
        Candidate masks upsampled to full resolution at a time; default 3 on the CPU, 63 on
        other devices (multiples of 3 waste nothing, see :func:`upsample_logits`). Does not
        change the results.
    **settings
        The official class's settings (``points_per_side``, ``points_per_batch``, ``pred_iou_thresh``...),
        same names and defaults, which its constructor stores; ``output_mode`` can only be
        ``"binary_mask"`` (the RLE modes serve no stage of the kit).

    ``self.last_timings`` holds the seconds per step of the last ``generate`` call (encoder,
    decoder: prompt encoder + mask decoder, upsample, filters: stability score, threshold,
    boxes, crop-edge filter and bit packing, nms, small_regions, records); on a GPU they are
    only approximate (no synchronisation). ``self.last_counts``: candidate masks decoded, left
    after the per-batch filters (IoU, stability, crop edge) and returned.
    """

    def __init__(self, model, *, mask_batch: int | None = None, **settings):
        if (settings.get("points_per_side", 32) is None) == (settings.get("point_grids") is None):
            raise ValueError("points_per_side, point_grids: expected exactly one of them, got "  # not an assertion
                             f"points_per_side={settings.get('points_per_side', 32)!r} and point_grids "
                             f"{'given' if settings.get('point_grids') is not None else 'None'}")
        if settings.get("output_mode", "binary_mask") != "binary_mask":
            raise ValueError(f"output_mode: expected 'binary_mask' (stage 1 reads (H, W) bool masks), got "
                             f"{settings['output_mode']!r}")
        check_int(settings.get("points_per_batch", 64), "points_per_batch", 1)
        super().__init__(model, **settings)
        self.mask_batch = None if mask_batch is None else check_int(mask_batch, "mask_batch", 1)
        self.last_timings: dict[str, float] = {}
        self.last_counts: dict[str, int] = {}

    # -- bookkeeping
    def _tick(self, step: str, start: float) -> float:
        now = time.perf_counter()
        self.last_timings[step] = self.last_timings.get(step, 0.0) + now - start
        return now

    def _chunk(self) -> int:
        return self.mask_batch or (3 if self.predictor.device.type == "cpu" else 63)  # whole groups of three

    @torch.no_grad()
    def generate(self, image: np.ndarray) -> list[dict]:
        """Mask records for an (H, W, 3) uint8 image, exactly as ``SamAutomaticMaskGenerator.generate``.

        Parameters
        ----------
        image : np.ndarray
            (H, W, 3) uint8, RGB.

        Returns
        -------
        list of dict
            One record per mask: ``segmentation`` ((H, W) bool), ``area``, ``bbox`` (XYWH),
            ``predicted_iou``, ``point_coords``,
            ``stability_score``, ``crop_box`` (XYWH), in the official order.
        """
        image = as_rgb_image(image, "image")
        self.last_timings = {}
        self.last_counts = {"candidates": 0, "after_filters": 0}
        data = self._generate_candidates(image)
        if self.min_mask_region_area > 0 and len(data["iou"]):
            data = self._postprocess_small_regions(data, max(self.box_nms_thresh, self.crop_nms_thresh))
        start = time.perf_counter()
        records = self._records(data)
        self._tick("records", start)
        self.last_counts["records"] = len(records)
        return records

    # -- candidates
    def _generate_candidates(self, image: np.ndarray) -> dict:
        """Every crop's NMS survivors, then the cross-crop NMS of the official ``_generate_masks``."""
        orig_size = image.shape[:2]
        crop_boxes, layer_idxs = generate_crop_boxes(orig_size, self.crop_n_layers, self.crop_overlap_ratio)
        crops = [self._process_crop(image, box, layer, orig_size, index)
                 for index, (box, layer) in enumerate(zip(crop_boxes, layer_idxs))]
        data = {key: torch.cat([c[key] for c in crops]) for key in ("boxes", "iou", "stability", "crop_boxes",
                                                                    "crop_index", "row")}
        data["points"] = np.concatenate([c["points"] for c in crops])
        data["packed"] = [c["packed"] for c in crops]
        data["crop_shapes"] = [(box[3] - box[1], box[2] - box[0]) for box in crop_boxes]
        data["crop_xy"] = [(box[0], box[1]) for box in crop_boxes]
        data["orig_size"] = orig_size
        # as torch.cat promotes in the official code: an empty crop's crop boxes (torch.tensor([])) are float32
        data["float_boxes"] = any(c["float_boxes"] for c in crops)
        data["float_crop_boxes"] = len(crops) > 1 and any(len(c["iou"]) == 0 for c in crops)
        if data["float_crop_boxes"]:  # so 1 / box_area below is computed in the same dtype too
            data["crop_boxes"] = data["crop_boxes"].float()
        if len(crop_boxes) > 1 and len(data["iou"]):
            start = time.perf_counter()
            scores = (1 / box_area(data["crop_boxes"])).to(data["boxes"].device)  # prefer smaller crops
            keep = batched_nms(data["boxes"].float(), scores, torch.zeros(len(scores), device=scores.device),
                               iou_threshold=self.crop_nms_thresh)
            data = _select(data, keep)
            self._tick("nms", start)
        return data

    def _process_crop(self, image: np.ndarray, crop_box: list[int], layer_idx: int,
                      orig_size: tuple[int, int], crop_index: int) -> dict:
        """One crop: embed, decode the grid batch by batch, filter, NMS; boxes and points uncropped."""
        x0, y0, x1, y1 = crop_box
        cropped = image[y0:y1, x0:x1, :]
        crop_size = cropped.shape[:2]
        start = time.perf_counter()
        self.predictor.set_image(cropped)
        start = self._tick("encoder", start)
        self._dense_pe = self.predictor.model.prompt_encoder.get_dense_pe()  # a constant: computed once, not per batch
        self._tick("decoder", start)
        points_for_image = self.point_grids[layer_idx] * np.array(crop_size)[None, ::-1]
        parts = [self._process_batch(points, crop_size, crop_box, orig_size)
                 for (points,) in batch_iterator(self.points_per_batch, points_for_image)]
        self.predictor.reset_image()
        start = time.perf_counter()
        crop = _cat_parts(parts, self.predictor.device)
        keep = batched_nms(crop["boxes"].float(), crop["iou"], torch.zeros(len(crop["iou"]), device=crop["iou"].device),
                           iou_threshold=self.box_nms_thresh)
        crop = _select(crop, keep)
        offset = torch.tensor([[x0, y0, x0, y0]], device=crop["boxes"].device)
        crop["boxes"] = crop["boxes"] + offset
        crop["points"] = crop["points"] + np.array([[x0, y0]])
        crop["crop_boxes"] = torch.tensor([crop_box], dtype=torch.int64).expand(len(keep), 4)
        crop["crop_index"] = torch.full((len(keep),), crop_index, dtype=torch.int64)
        crop["row"] = torch.arange(len(keep))
        crop["float_boxes"] = any(part["float_boxes"] for part in parts)
        self._tick("nms", start)
        return crop

    def _decode(self, points: np.ndarray, im_size: tuple[int, int]):
        """Prompt encoder + mask decoder on one batch, as ``SamPredictor.predict_torch`` calls them
        (with the crop's ``get_dense_pe()``, the same tensor for every batch)."""
        model = self.predictor.model
        transformed = self.predictor.transform.apply_coords(points, im_size)
        in_points = torch.as_tensor(transformed, device=self.predictor.device)
        in_labels = torch.ones(in_points.shape[0], dtype=torch.int, device=in_points.device)
        sparse, dense = model.prompt_encoder(points=(in_points[:, None, :], in_labels[:, None]), boxes=None, masks=None)
        low_res, iou = model.mask_decoder(image_embeddings=self.predictor.features,
                                          image_pe=self._dense_pe,
                                          sparse_prompt_embeddings=sparse, dense_prompt_embeddings=dense,
                                          multimask_output=True)
        return low_res.flatten(0, 1), iou.flatten(0, 1)

    def _process_batch(self, points: np.ndarray, im_size: tuple[int, int], crop_box: list[int],
                       orig_size: tuple[int, int]) -> dict:
        """One prompt batch: IoU filter at low resolution, then survivors upsampled a few at a time."""
        start = time.perf_counter()
        low_res, iou = self._decode(points, im_size)
        start = self._tick("decoder", start)
        self.last_counts["candidates"] += len(iou)
        per_point = len(iou) // len(points)
        candidates = torch.arange(len(iou), device=iou.device)
        if self.pred_iou_thresh > 0.0:
            candidates = candidates[iou > self.pred_iou_thresh]
        model, out = self.predictor.model, {"packed": [], "boxes": [], "index": [], "stability": []}
        for chunk in candidates.split(self._chunk()) if len(candidates) else ():
            logits = upsample_logits(low_res[chunk], model.image_encoder.img_size, self.predictor.input_size, im_size)
            start = self._tick("upsample", start)
            stability = stability_scores(logits, model.mask_threshold, self.stability_score_offset)
            if self.stability_score_thresh > 0.0:
                passed = stability >= self.stability_score_thresh
                chunk, stability, logits = chunk[passed], stability[passed], logits[passed]
            if len(chunk):
                packed, boxes = masks_and_boxes(logits, model.mask_threshold)
                for key, value in (("packed", packed), ("boxes", boxes), ("index", chunk), ("stability", stability)):
                    out[key].append(value)
            start = self._tick("filters", start)
        index = torch.cat(out["index"]) if out["index"] else candidates[:0]
        # The official code's dtypes: a batch left with no mask gets float32 boxes from batched_mask_to_box,
        # and torch.cat then makes the whole crop's boxes float32 (records show 0.0, not 0).
        part = {"float_boxes": not out["index"], "packed_shape": (im_size[0], (im_size[1] + 7) // 8)}
        if out["index"]:
            boxes = torch.cat(out["boxes"])
            keep = ~is_box_near_crop_edge(boxes, crop_box, [0, 0, orig_size[1], orig_size[0]])
            index, keep_cpu = index[keep.to(index.device)], keep.cpu()
            part.update(packed=torch.cat(out["packed"])[keep_cpu], boxes=boxes[keep],
                        stability=torch.cat(out["stability"])[keep.to(iou.device)])
            self._tick("filters", start)
        self.last_counts["after_filters"] += len(index)
        part.update(iou=iou[index], points=points[(index // per_point).cpu().numpy()])
        return part

    # -- min_mask_region_area
    def _full_mask(self, data: dict, i: int) -> np.ndarray:
        """Candidate ``i`` as an (H, W) bool mask of the original image (uncropped)."""
        crop, row = int(data["crop_index"][i]), int(data["row"][i])
        h, w = data["crop_shapes"][crop]
        x0, y0 = data["crop_xy"][crop]
        mask = unpack_mask(data["packed"][crop][row], (h, w))
        if (h, w) == tuple(data["orig_size"]):
            return mask
        full = np.zeros(data["orig_size"], dtype=bool)
        full[y0:y0 + h, x0:x0 + w] = mask
        return full

    def _postprocess_small_regions(self, data: dict, nms_thresh: float) -> dict:
        """The official ``postprocess_small_regions``: fill small holes, drop small islands, NMS again."""
        start = time.perf_counter()
        new_boxes, scores, changed_masks = [], [], {}
        for i in range(len(data["iou"])):
            mask = self._full_mask(data, i)
            mask, changed_holes = remove_small_regions(mask, self.min_mask_region_area, mode="holes")
            mask, changed_islands = remove_small_regions(mask, self.min_mask_region_area, mode="islands")
            new_boxes.append(batched_mask_to_box(torch.as_tensor(mask)[None])[0])
            scores.append(float(not (changed_holes or changed_islands)))  # NMS prefers unchanged masks
            if scores[-1] == 0.0:
                changed_masks[i] = mask
        boxes = torch.stack(new_boxes)
        keep = batched_nms(boxes.float(), torch.as_tensor(scores), torch.zeros(len(boxes)), iou_threshold=nms_thresh)
        data = dict(data)
        data["boxes"] = data["boxes"].clone()
        data["full_masks"] = {}
        for i in keep.tolist():
            if i in changed_masks:
                data["full_masks"][i] = changed_masks[i]
                data["boxes"][i] = boxes[i].to(data["boxes"].device)
        data = _select(data, keep)
        self._tick("small_regions", start)
        return data

    # -- records
    def _records(self, data: dict) -> list[dict]:
        """The official record dicts (same keys, order and Python types)."""
        boxes = data["boxes"].cpu().numpy().astype(np.float32 if data["float_boxes"] else np.int64)
        crop_boxes = data["crop_boxes"].cpu().numpy().astype(np.float32 if data["float_crop_boxes"] else np.int64)
        boxes[:, 2:] -= boxes[:, :2]
        crop_boxes[:, 2:] -= crop_boxes[:, :2]
        ious, stabilities = data["iou"].cpu().numpy().tolist(), data["stability"].cpu().numpy().tolist()
        full_masks = data.get("full_masks", {})
        records = []
        for i in range(len(ious)):
            mask = full_masks[i] if i in full_masks else self._full_mask(data, i)
            records.append({"segmentation": mask, "area": int(np.count_nonzero(mask)),
                            "bbox": boxes[i].tolist(), "predicted_iou": ious[i],
                            "point_coords": [data["points"][i].tolist()], "stability_score": stabilities[i],
                            "crop_box": crop_boxes[i].tolist()})
        return records


def _cat_parts(parts: list[dict], device) -> dict:
    """One crop's per-batch survivors concatenated once (no per-batch copies of earlier batches)."""
    full = [part for part in parts if "packed" in part]  # batches with a survivor
    empty = {"packed": torch.zeros((0, *parts[0]["packed_shape"]), dtype=torch.uint8),
             "boxes": torch.zeros((0, 4), dtype=torch.int64, device=device), "stability": torch.zeros(0, device=device)}
    crop = {key: torch.cat([part[key] for part in full]) if full else value for key, value in empty.items()}
    return {**crop, "iou": torch.cat([part["iou"] for part in parts]),
            "points": np.concatenate([part["points"] for part in parts])}


def _select(data: dict, keep: torch.Tensor) -> dict:
    """Candidates ``keep`` (indices, in that order) of a candidate table (its tensors and arrays; the rest as is)."""
    out = {key: value[keep.to(value.device)] if torch.is_tensor(value) else
           value[keep.cpu().numpy()] if isinstance(value, np.ndarray) else value for key, value in data.items()}
    if "full_masks" in data:
        order = keep.tolist()
        out["full_masks"] = {new: data["full_masks"][old] for new, old in enumerate(order) if old in data["full_masks"]}
    return out
