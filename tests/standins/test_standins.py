"""The weight-free stand-ins: interface contract, determinism, and the properties that make
them a faithful teaching substitute (proposals with objects / unions / planes, SAM's
stability score, focused vs diffuse heads, GrabCut tightening a proposal)."""
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from tests.support.backend_contract import check_patch_descriptor, check_prompted_segmenter, check_proposal_generator

from zisvfm_lite.algorithms.background import (background_patch_index, background_similarity, entropy_weights,
                                               patch_coverage)
from zisvfm_lite.algorithms.depth_colormap import colorize_depth
from zisvfm_lite.models.interfaces import Backends
from zisvfm_lite.standins import (DepthProposalGenerator, GrabCutPromptedSegmenter, HandcraftedPatchDescriptor,
                                  build_standin_backends)
from zisvfm_lite.standins.regions import BorderStats, agglomerate

SAMPLES = Path(__file__).resolve().parents[2].parent / "shared" / "samples"
H, W = 240, 320


def two_boxes_on_a_plane():
    """A slightly tilted plane (~1000 mm) with two touching boxes of different heights.

    Box A (top at 880 mm) and box B (top at 900 mm) share an edge: their 20 mm step (2.2 %
    of the depth) is a wall at the "object" tolerance (1.2 %) but not at the "union" one
    (3.5 %); the 100+ mm steps to the plane are walls everywhere. Each box's bounding box
    covers a third of the union's, so box NMS at 0.5 keeps all three.
    """
    yy, xx = np.mgrid[0:H, 0:W]
    depth = 1000.0 + 0.3 * (yy - H / 2)
    a = (yy >= 60) & (yy < 140) & (xx >= 80) & (xx < 160)
    b = (yy >= 100) & (yy < 180) & (xx >= 160) & (xx < 240)
    depth[a] = 880.0
    depth[b] = 900.0
    rgb = np.full((H, W, 3), 128, np.uint8)
    rgb[a] = (200, 40, 40)
    rgb[b] = (40, 40, 200)
    return rgb, depth, a, b


def iou(m, g):
    return (m & g).sum() / (m | g).sum()


def best_iou(records, target):
    return max(iou(np.asarray(r["segmentation"]), target) for r in records)


@pytest.fixture(scope="module")
def scene():
    return two_boxes_on_a_plane()


@pytest.fixture(scope="module")
def proposals(scene):
    rgb, depth, a, b = scene
    gen = DepthProposalGenerator(points_per_side=16)
    return gen, check_proposal_generator(gen, colorize_depth(depth), depth)


# ------------------------------------------------------------------ backends / contract
def test_build_standin_backends_are_marked_and_configurable():
    backends = build_standin_backends(seed=3, proposals_points_per_side=8, segmenter_iterations=2)
    assert isinstance(backends, Backends) and backends.is_standin
    assert backends.proposals.points_per_side == 8 and backends.segmenter.iterations == 2
    assert backends.segmenter.seed == 3
    for model in (backends.proposals, backends.descriptor, backends.segmenter):
        assert model.is_standin is True and "stand-in" in model.name
    assert "STAND-IN" in backends.label()
    with pytest.raises(ValueError, match="points_per_side"):
        build_standin_backends(points_per_side=8)
    with pytest.raises(ValueError, match="options"):
        build_standin_backends(proposals_no_such_option=1)


def test_descriptor_contract_on_a_480x640_image():
    rgb = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    f = check_patch_descriptor(HandcraftedPatchDescriptor(), rgb)
    assert f.grid_shape == (35, 46) and f.padded_shape == (490, 644)
    assert f.attention.shape[0] == 6 and len(f.head_names) == 6


def test_segmenter_contract_points_and_boxes(scene):
    rgb, depth, a, b = scene
    seg = GrabCutPromptedSegmenter()
    pts = [np.array([[120, 100]]), np.array([[200, 140]])]
    check_prompted_segmenter(seg, rgb, points=pts, proposals=np.stack([a, b]))
    check_prompted_segmenter(seg, rgb, points=pts)
    check_prompted_segmenter(seg, rgb, boxes=np.array([[80, 60, 159, 139]]))


def test_bad_inputs_raise_value_errors(scene):
    rgb, depth, a, b = scene
    gen = DepthProposalGenerator(points_per_side=4)
    with pytest.raises(ValueError, match="depth_mm"):
        gen.generate(colorize_depth(depth), depth_mm=np.full((H, W), np.nan))
    with pytest.raises(ValueError, match="colorized_depth"):
        gen.generate(None, None)
    with pytest.raises(ValueError, match="points_per_side"):
        DepthProposalGenerator(points_per_side=0)
    with pytest.raises(ValueError, match="soft_logits"):
        DepthProposalGenerator().soft_logits((1, 1))
    with pytest.raises(ValueError, match="rgb"):
        HandcraftedPatchDescriptor().describe(rgb.astype(np.float32))
    seg = GrabCutPromptedSegmenter()
    with pytest.raises(ValueError, match="set_image"):
        seg.segment(points=[np.array([[1, 1]])])
    seg.set_image(rgb)
    with pytest.raises(ValueError, match="neither"):
        seg.segment()
    with pytest.raises(ValueError, match="proposals"):
        seg.segment(points=[np.array([[1, 1]])], proposals=np.stack([a, b]))


# ------------------------------------------------------------------ stage 1
def test_proposals_contain_each_box_their_union_and_the_plane(scene, proposals):
    rgb, depth, a, b = scene
    gen, records = proposals
    assert best_iou(records, a) > 0.9
    assert best_iou(records, b) > 0.9
    assert best_iou(records, a | b) > 0.9
    assert best_iou(records, ~(a | b)) > 0.9
    granularity = {r["granularity"] for r in records if iou(r["segmentation"], a | b) > 0.9}
    assert granularity == {"union"}
    # SAM's grid, kept for the notebook; every point has one detail per granularity.
    assert gen.last_point_grid.shape == (16 * 16, 2)
    assert len(gen.last_point_details) == 16 * 16 * len(gen.granularities)
    assert sum(d.status == "kept" for d in gen.last_point_details) == len(records)


def test_proposals_from_the_colorized_depth_alone(scene):
    """Without depth_mm the stand-in inverts the viridis colours to a relative depth."""
    rgb, depth, a, b = scene
    records = DepthProposalGenerator(points_per_side=16).generate(colorize_depth(depth))
    assert best_iou(records, a) > 0.9 and best_iou(records, b) > 0.9


def test_stability_score_is_sams_on_the_tolerance_margin_logits():
    """Oracle: segment_anything's calculate_stability_score on soft_logits equals the
    stability the generator reports (area ratio of the nested regions at 1 -/+ offset)."""
    from segment_anything.utils.amg import calculate_stability_score

    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[0:H, 0:W]
    depth = 1000.0 + 0.3 * (yy - H / 2) + rng.normal(0, 2.0, (H, W))
    for cy, cx, r, dz in ((80, 90, 35, 60), (150, 220, 40, 15), (170, 80, 30, 12)):
        blob = (yy - cy) ** 2 + (xx - cx) ** 2 < r ** 2
        depth[blob] -= dz
    gen = DepthProposalGenerator(points_per_side=6, stability_score_thresh=0.0)
    gen.generate(None, depth)
    details = [d for d in gen.last_point_details if d.status != "hole"]
    assert min(d.stability for d in details) < 0.95          # not all trivially stable
    sample = [d for d in details if d.stability < 0.95][:6] + details[::6]
    checked = 0
    for d in sample:
        logits = torch.from_numpy(gen.soft_logits(d.point, d.granularity))[None]
        expected = calculate_stability_score(logits, 0.0, gen.stability_offset).item()
        assert d.stability == pytest.approx(expected, abs=1e-6)   # SAM computes in float32
        checked += 1
    assert checked >= 15


def test_stability_threshold_filters_leaky_regions(scene):
    rgb, depth, a, b = scene
    loose = DepthProposalGenerator(points_per_side=8, stability_score_thresh=0.0).generate(None, depth)
    strict = DepthProposalGenerator(points_per_side=8, stability_score_thresh=1.0).generate(None, depth)
    assert all(r["stability_score"] >= 1.0 for r in strict)
    assert len(strict) <= len(loose)


def test_min_mask_region_area_is_sams_post_processing(scene):
    """SAM's ``min_mask_region_area`` fills holes and drops islands below the area, but keeps a mask's
    largest island even when it is smaller: the one-piece masks here come back unchanged."""
    rgb, depth, a, b = scene
    default = DepthProposalGenerator(points_per_side=8).generate(None, depth)
    cleaned = DepthProposalGenerator(points_per_side=8, min_mask_region_area=2000).generate(None, depth)
    assert len(cleaned) == len(default) == 4
    assert all(np.array_equal(c["segmentation"], d["segmentation"]) for c, d in zip(cleaned, default))
    # Above the image's area every mask's outside is a "hole": all masks fill the frame, NMS keeps one.
    whole = DepthProposalGenerator(points_per_side=8, min_mask_region_area=depth.size + 1).generate(None, depth)
    assert len(whole) == 1 and whole[0]["segmentation"].all()


def test_agglomerate_matches_skimage_merge_hierarchical():
    """Oracle: the heap-based merging gives the same partitions as
    skimage.graph.merge_hierarchical with a mean-boundary weight."""
    from skimage.graph import RAG, merge_hierarchical

    rng = np.random.default_rng(4)
    n = 60
    labels = np.arange(1, n + 1).reshape(6, 10)
    pairs = {}
    for (y, x) in np.ndindex(labels.shape):
        for dy, dx in ((0, 1), (1, 0)):
            if y + dy < 6 and x + dx < 10:
                key = tuple(sorted((labels[y, x], labels[y + dy, x + dx])))
                pairs[key] = (rng.uniform(0, 2), rng.integers(1, 6))
    keys = sorted(pairs)
    stats = BorderStats(a=np.array([k[0] for k in keys]), b=np.array([k[1] for k in keys]),
                        total=np.array([pairs[k][0] * pairs[k][1] for k in keys]),
                        count=np.array([float(pairs[k][1]) for k in keys]), clear=np.zeros(len(keys)))
    areas = np.ones(n + 1, int)
    for t in (0.5, 1.0, 1.3):
        ours = agglomerate(n, stats, areas, [t])[0].root[labels]
        rag = RAG()
        for i in range(1, n + 1):
            rag.add_node(i, labels=[i])
        for k in keys:
            rag.add_edge(*k, weight=pairs[k][0], count=pairs[k][1])

        def weight(graph, src, dst, nb):
            e1, e2 = graph[src].get(nb), graph[dst].get(nb)
            c = (e1["count"] if e1 else 0) + (e2["count"] if e2 else 0)
            s = (e1["weight"] * e1["count"] if e1 else 0) + (e2["weight"] * e2["count"] if e2 else 0)
            return {"weight": s / c, "count": c}

        theirs = merge_hierarchical(labels, rag, t, rag_copy=False, in_place_merge=True,
                                    merge_func=lambda g, s, d: None, weight_func=weight)
        same_ours = ours.ravel()[:, None] == ours.ravel()[None, :]
        same_theirs = theirs.ravel()[:, None] == theirs.ravel()[None, :]
        assert np.array_equal(same_ours, same_theirs), t


def test_proposals_are_deterministic(scene):
    rgb, depth, a, b = scene
    r1 = DepthProposalGenerator(points_per_side=8).generate(None, depth)
    r2 = DepthProposalGenerator(points_per_side=8).generate(None, depth)
    assert len(r1) == len(r2)
    for x, y in zip(r1, r2):
        assert np.array_equal(x["segmentation"], y["segmentation"]) and x["bbox"] == y["bbox"]


# ------------------------------------------------------------------ stage 2
def test_descriptor_separates_background_from_objects():
    """Uniform textured background + two coloured squares: Eq. (3) picks a background patch,
    Eq. (5) similarity is near 1 on the background and below tau = 0.47 on the objects."""
    rng = np.random.default_rng(2)
    rgb = np.clip(rng.normal(120, 6, (224, 280, 3)), 0, 255).astype(np.uint8)
    objects = np.zeros((224, 280), bool)
    rgb[28:84, 42:112] = (220, 40, 30)
    rgb[140:196, 168:238] = (30, 60, 210)
    objects[28:84, 42:112] = objects[140:196, 168:238] = True
    from zisvfm_lite.standins.descriptor import KEY_BOUND

    f = HandcraftedPatchDescriptor().describe(rgb)
    w = entropy_weights(f.attention)
    index = background_patch_index(f.attention, w)
    cover = patch_coverage(objects[None], f.grid_shape)[0].ravel()
    assert cover[index] == 0
    sim = background_similarity(f.keys, w, index)
    assert np.median(sim[cover == 0]) > 0.9
    assert sim[cover == 1].max() < 0.47
    # Bounded keys (as DINOv2's): no head's key part is longer than KEY_BOUND, so even these
    # saturated colours stay near 1 / sqrt(1 + KEY_BOUND^2) ~ 0.2 rather than near 0.
    assert np.linalg.norm(f.keys[..., 1:], axis=-1).max() <= KEY_BOUND + 1e-9
    assert 0.15 < sim[cover == 1].min()
    # The weighted attention concentrates on the objects (patches touching them; the
    # local-contrast head looks at their outlines rather than their flat interiors).
    touching = cover > 0
    mass = (w @ f.attention) / w.sum()
    assert mass[touching].sum() > 3 * touching.mean()
    assert f.attention[f.head_names.index("colour"), cover == 1].sum() > 0.9


def test_robust_z_core_share_measures_the_dominant_surface():
    """core_share = 0.5 is the textbook 1.4826 MAD; on one Gaussian any share estimates its
    sd. On 60 % table + 20 % wall + 20 % floor (30 deviations either side) the MAD is
    inflated by the other surfaces (z of the table in units of ~2 sd); the 0.3 core is
    inflated less, so the table's z-scores spread wider (are in smaller units)."""
    from zisvfm_lite.standins.descriptor import robust_z

    rng = np.random.default_rng(5)
    gauss = rng.normal(10.0, 2.0, (20000, 1))
    for q in (0.5, 0.3, 0.2):
        assert abs(np.std(robust_z(gauss, core_share=q)) - 1.0) < 0.05, q
    med = np.median(gauss, axis=0)
    mad = 1.4826 * np.median(np.abs(gauss - med), axis=0)
    assert np.allclose(robust_z(gauss), (gauss - med) / mad)           # default: exactly the MAD
    mixed = np.concatenate([rng.normal(0.0, 1.0, 6000), rng.normal(30.0, 1.0, 2000),
                            rng.normal(-30.0, 1.0, 2000)])[:, None]
    table = slice(0, 6000)
    sd_mad, sd_core = np.std(robust_z(mixed)[table]), np.std(robust_z(mixed, core_share=0.3)[table])
    assert sd_mad < 0.55 and sd_core > sd_mad + 0.05                    # measured ~0.49 and ~0.57
    with pytest.raises(ValueError, match="core_share"):
        HandcraftedPatchDescriptor(core_share=1.0)


def test_robust_trend_recovers_the_surface_under_the_objects():
    """A planar field a + b row + c column with a third of its patches lifted far off it (the
    objects) is recovered to rounding error (the biweight gives the outliers no weight); a
    constant feature has a constant trend; the option refuses what is not a bool."""
    from zisvfm_lite.standins.descriptor import robust_trend

    h, w = 10, 12
    rows, cols = np.divmod(np.arange(h * w), w)
    plane = 3.0 + 2.0 * (rows / (h - 1) - 0.5) - 5.0 * (cols / (w - 1) - 0.5)
    features = np.stack([plane, np.full(h * w, 7.0)], axis=1)
    lifted = features.copy()
    lifted[:40, 0] += 40.0
    assert np.abs(robust_trend(lifted, (h, w)) - features).max() < 1e-9
    with pytest.raises(TypeError, match="detrend: expected True or False"):
        HandcraftedPatchDescriptor(detrend=1)


def test_detrend_separates_a_darker_binder_from_a_table_lit_from_one_side():
    """A grey table whose light falls off from left to right (to 40 %), a binder 15 % darker than
    the table around it in the middle. Against the image median its lightness is no more unusual
    than the table's own (the shading spans the whole range); with the planar trend removed it
    is many deviations off, and the table patches stay within about one."""
    from zisvfm_lite.standins.descriptor import patch_cues, robust_trend, robust_z

    rng = np.random.default_rng(4)
    h, w = 280, 420
    shade = np.linspace(1.0, 0.4, w)[None, :, None]
    rgb = shade * np.array([190.0, 190.0, 186.0]) + rng.normal(0, 2.0, (h, w, 3))
    binder = np.zeros((h, w), bool)
    binder[98:182, 168:266] = True
    rgb[binder] = (0.85 * shade * np.array([190.0, 196.0, 180.0]) + rng.normal(0, 2.0, (h, w, 3)))[binder]
    colour = patch_cues(np.clip(rgb, 0, 255).astype(np.uint8), 14)["colour"]
    grid, f = colour.shape[:2], colour.reshape(-1, 3)
    inside = patch_coverage(binder[None], grid)[0].ravel() == 1
    plain, detrended = robust_z(f, core_share=0.3), robust_z(f - robust_trend(f, grid), core_share=0.3)
    lightness = 0
    assert np.median(np.abs(plain[inside, lightness])) < 1.0           # measured 0.3
    assert np.median(np.abs(detrended[inside, lightness])) > 8.0       # measured 17.8
    assert np.all(np.median(np.abs(detrended[~inside]), axis=0) < 1.0)  # measured ~0.6


def test_far_rarity_counts_only_look_alikes_away_from_a_patch():
    """far_pairs is the exact distance test; with it, a compact block of one appearance is
    no longer 'common' (its look-alikes are all near), a stripe spanning the frame still is."""
    from zisvfm_lite.standins.descriptor import far_pairs, rarity_gain

    far = far_pairs((3, 4), 2.0)
    rows, cols = np.divmod(np.arange(12), 4)
    d2 = (rows[:, None] - rows[None, :]) ** 2 + (cols[:, None] - cols[None, :]) ** 2
    assert np.array_equal(far, d2 >= 4) and not far.diagonal().any()
    grid = (20, 20)
    z = np.zeros((400, 1))
    block = np.zeros(grid, bool)
    block[2:6, 2:6] = True                      # 16 patches = 4 %, compact
    stripe = np.zeros(grid, bool)
    stripe[15, :] = True                        # 20 patches = 5 %, across the frame
    z[block.ravel()] = 10.0
    z[stripe.ravel()] = -10.0
    plain = rarity_gain(z, 0.5, 0.03)
    spatial = rarity_gain(z, 0.5, 0.03, far_pairs(grid, 5.0))
    assert plain[block.ravel()].max() < 0.3 and plain[stripe.ravel()].max() < 0.3
    assert spatial[block.ravel()].min() > 0.9
    assert spatial[stripe.ravel()].max() < 0.45                 # measured 0.40: still common
    with pytest.raises(ValueError, match="rarity_radius"):
        HandcraftedPatchDescriptor(rarity_radius=-1.0)


def test_heads_differ_in_focus():
    """Entropy weighting needs heads that differ: on a colour-only difference, the colour
    head is more focused (lower entropy) than the texture head."""
    from zisvfm_lite.algorithms.background import attention_entropy

    rng = np.random.default_rng(3)
    rgb = np.clip(rng.normal(120, 8, (224, 224, 3)), 0, 255).astype(np.uint8)
    rgb[56:112, 56:112] = np.clip(rng.normal(120, 8, (56, 56, 3)) + [80, -60, -60], 0, 255).astype(np.uint8)
    desc = HandcraftedPatchDescriptor()
    e = dict(zip(desc.head_names, attention_entropy(desc.describe(rgb).attention)))
    assert e["colour"] < e["texture"] - 0.5
    assert len({round(v, 3) for v in e.values()}) > 1


def test_layout_head_is_diffuse_and_position_dependent(scene):
    """The layout head stands in for DINOv2's non-object-centric heads: the flattest
    attention (highest Eq. (1) entropy, so the smallest Eq. (2) weight), and keys that
    make far-apart patches of the same uniform surface look different."""
    from zisvfm_lite.algorithms.background import attention_entropy

    rgb = scene[0]
    desc = HandcraftedPatchDescriptor()
    f = desc.describe(rgb)
    e = attention_entropy(f.attention)
    layout = f.head_names.index("layout")
    assert np.argmax(e) == layout and np.argmin(entropy_weights(f.attention)) == layout
    assert e[layout] > np.log2(f.attention.shape[1]) - 0.2          # near-uniform row
    # Two corners of the uniform grey plane: identical appearance keys, different layout keys.
    grid = f.grid_shape
    top_left, bottom_right = 0, grid[0] * grid[1] - 1
    k = f.keys / np.linalg.norm(f.keys, axis=2, keepdims=True)
    cos = (k[:, top_left] * k[:, bottom_right]).sum(axis=1)
    others = [i for i in range(len(f.head_names)) if i != layout]
    assert cos[others].min() > 0.99 and cos[layout] < 0.5
    # layout_gain = 0 makes the head's key [1, 0] everywhere, i.e. uninformative.
    flat = HandcraftedPatchDescriptor(layout_gain=0.0).describe(rgb).keys[layout]
    assert np.allclose(flat[:, 1:], 0) and np.allclose(flat[:, 0], 1)


# ------------------------------------------------------------------ stage 3
def _square_scene():
    rng = np.random.default_rng(5)
    rgb = np.clip(rng.normal(110, 10, (160, 200, 3)), 0, 255).astype(np.uint8)
    truth = np.zeros((160, 200), bool)
    truth[50:110, 60:140] = True
    rgb[truth] = np.clip(rng.normal((210, 60, 50), 10, (truth.sum(), 3)), 0, 255).astype(np.uint8)
    return rgb, truth


def test_grabcut_tightens_a_loose_proposal_to_the_colour_edges():
    rgb, truth = _square_scene()
    loose = cv2.dilate(truth.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)   # 4 px too big
    seg = GrabCutPromptedSegmenter()
    seg.set_image(rgb)
    mask = seg.segment(points=[np.array([[100, 80], [80, 70], [120, 95]])], proposals=loose[None])[0]
    assert seg.last_fallbacks == [False]
    assert iou(mask, truth) > 0.97 > iou(loose, truth)


def test_grabcut_box_prompt_and_collapse_guard():
    rgb, truth = _square_scene()
    seg = GrabCutPromptedSegmenter()
    seg.set_image(rgb)
    assert iou(seg.segment(boxes=np.array([[55, 45, 145, 115]]))[0], truth) > 0.95
    # A guard that tolerates no change at all: every result falls back to the proposal.
    strict = GrabCutPromptedSegmenter(min_keep=1.0, max_grow=1.0)
    strict.set_image(rgb)
    loose = cv2.dilate(truth.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    out = strict.segment(points=[np.array([[100, 80]])], proposals=loose[None])
    assert strict.last_fallbacks == [True] and np.array_equal(out[0], loose)


def test_grabcut_is_deterministic_for_a_seed():
    rgb, truth = _square_scene()
    noisy = truth.copy()
    noisy[50:60, 60:140] = False      # a proposal that misses the top rows
    outs = []
    for _ in range(2):
        seg = GrabCutPromptedSegmenter(seed=7)
        seg.set_image(rgb)
        outs.append(seg.segment(points=[np.array([[100, 80]])], proposals=noisy[None]))
    assert np.array_equal(outs[0], outs[1])


# ------------------------------------------------------------------ whole pipeline
def _evaluate(scenes):
    from tests.benchmarks.standins import evaluate_scene
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM

    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    return {s.name: evaluate_scene(model, s)[0] for s in scenes}


def test_entropy_weighting_raises_precision_on_the_bundled_scenes():
    """Table IV's mechanism on the stand-in: the same proposals and patch features scored
    with Eq. (2) weights and with all weights 1. Without weighting the diffuse layout head
    lets a background mask (a table far from the background patch) through; with it, the
    focused heads decide, so overlap precision and F rise and recall does not fall."""
    from zisvfm_lite.algorithms.background import remove_background_masks
    from zisvfm_lite.algorithms.independent_masks import make_masks_independent
    from zisvfm_lite.algorithms.label_maps import masks_to_labels
    from zisvfm_lite.evaluation import evaluate_dataset, evaluate_frame
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes import bundled_scenes

    weighted = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    unweighted = ZISVFM(PipelineConfig(backend="standin", entropy_weighting=False), verbose=False)
    frames = {True: [], False: []}
    for s in bundled_scenes():
        _, _, raw = weighted.propose(s.depth)
        c = weighted.config
        independent = make_masks_independent(weighted.clean_proposals(raw, s.depth), c.iou_threshold,
                                              c.max_combination)
        features = weighted.backends.descriptor.describe(s.rgb)
        for flag, model in ((True, weighted), (False, unweighted)):
            *_, scores = model.background_scores(features, independent)
            kept, _ = remove_background_masks(independent, scores, model.config.tau)
            frames[flag].append(evaluate_frame(masks_to_labels(kept), np.asarray(s.labels)))
    w, wo = evaluate_dataset(frames[True]), evaluate_dataset(frames[False])
    assert w["overlap_precision"] >= wo["overlap_precision"] + 0.08     # measured +0.116
    assert w["overlap_f"] >= wo["overlap_f"] + 0.05                     # measured +0.083
    assert w["overlap_recall"] >= wo["overlap_recall"] - 1e-9


def _assert_stages_earn_their_place(results, stage3_slack: float = 0.0):
    stage = lambda name, key: np.mean([r[name][key] for r in results.values()])  # noqa: E731
    assert stage("- bg", "overlap_precision") > stage("raw", "overlap_precision") + 0.3
    assert stage("+ prompts", "boundary_f") >= stage("- bg", "boundary_f") - stage3_slack


def test_standin_pipeline_on_the_bundled_scenes():
    from zisvfm_lite.scenes import bundled_scenes

    results = _evaluate(bundled_scenes())
    f = [r["+ prompts"]["overlap_f"] for r in results.values()]
    assert np.mean(f) >= 0.88           # measured 0.906 (issues 13 and 26: keep >= 0.88)
    _assert_stages_earn_their_place(results)


@pytest.mark.skipif(not SAMPLES.is_dir(), reason="../shared/samples is not present")
def test_standin_pipeline_on_the_real_samples():
    from zisvfm_lite.scenes import shared_sample_scenes

    results = _evaluate(shared_sample_scenes(SAMPLES))
    if not results:
        pytest.skip("no sample scenes in ../shared/samples")
    measured = {"hiod_cabinet": 0.884, "ocid_a": 0.754, "ocid_b": 0.789}
    for name, r in results.items():
        if name in measured:
            assert r["+ prompts"]["overlap_f"] >= measured[name] - 0.06, name
    # Issue 26's floor; measured 0.809 with the stand-ins kept to what earns its place on the
    # synthetic scenes. The pipeline is deterministic on every CPU (tests/test_portable_outputs.py),
    # so this is no coin toss.
    assert np.mean([r["+ prompts"]["overlap_f"] for r in results.values()]) >= 0.80
    # GrabCut on the real frames' soft colours moves the depth proposals' borders by a few
    # boundary-F points (stage 3 helps on every synthetic set instead).
    _assert_stages_earn_their_place(results, stage3_slack=0.05)


# ------------------------------------------------------------------ smoothing and intrinsics
def _plane_depth(shape, normal, offset, camera):
    """Depth (mm) of the plane n . X = offset seen through ``camera`` (exact ray casting)."""
    h, w = shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = np.stack([(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones_like(u)], -1)
    return offset / (rays @ np.asarray(normal, np.float64))


def _table_with_objects(shape=(H, W)):
    """A table plane tilted 35 degrees towards the camera, 1 m away, with a book 16 mm thick
    and a box 60 mm high standing on it (depth via exact back-projection). 16 mm is above
    the plane tolerance (3 noise deviations, ~10 mm at 1 m); a 2 mm card would not be."""
    from zisvfm_lite.camera import as_intrinsics

    camera = as_intrinsics(None, shape)
    c, s = np.cos(np.radians(35.0)), np.sin(np.radians(35.0))
    normal = np.array([0.0, -c, -s])                 # faces the camera (y down, z forward)
    offset = -1000.0 * s
    depth = _plane_depth(shape, normal, offset, camera)
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    book = (yy >= 60) & (yy < 110) & (xx >= 60) & (xx < 150)
    box = (yy >= 130) & (yy < 190) & (xx >= 190) & (xx < 260)
    for mask, height in ((book, 16.0), (box, 60.0)):
        depth[mask] = _plane_depth(shape, normal, offset + height, camera)[mask]   # towards the camera
    return depth, camera, normal, book, box


def test_a_frame_without_depth_says_so():
    from zisvfm_lite.standins.proposals import StandinWarning

    gen = DepthProposalGenerator(points_per_side=8)
    with pytest.warns(StandinWarning, match="no depth"):
        assert gen.generate(None, np.zeros((H, W))) == []


def test_equal_neighbour_run_and_the_two_smoothing_regimes():
    """Hand-counted runs: a staircase of 8-pixel terraces has runs of 8 px (terraced: 3 px
    smoothing), a ramp that changes every pixel runs of 1 px (dithered: 2 px); jumps over
    1 % and holes are not pairs of one surface. The generator records the sigma it used,
    and a fixed sigma is still accepted; anything else is refused by name."""
    from zisvfm_lite.standins.geometry import equal_neighbour_run, smoothing_for

    cols = np.arange(64)
    terraces = np.tile(1000.0 + cols // 8, (16, 1))          # 56 equal pairs, 7 steps per row
    assert equal_neighbour_run(terraces) == pytest.approx(63 / 7)
    assert smoothing_for(terraces) == 3.0
    ramp = np.tile(1000.0 + cols, (16, 1))
    assert equal_neighbour_run(ramp) == 1.0 and smoothing_for(ramp) == 2.0
    holed = terraces.copy()
    holed[:, 8::8] = 0.0                                      # every step lands on a hole
    holed[:, 4] = 1500.0                                      # a jump of 50 %: another surface
    assert equal_neighbour_run(holed) == float("inf")
    assert equal_neighbour_run(np.zeros((4, 4))) == 1.0
    gen = DepthProposalGenerator(points_per_side=8)
    gen.generate(None, depth_mm=terraces.repeat(4, axis=0))
    assert gen.last_frame.smoothing_sigma == 3.0
    fixed = DepthProposalGenerator(points_per_side=8, smoothing_sigma=2.5)
    fixed.generate(None, depth_mm=terraces.repeat(4, axis=0))
    assert fixed.last_frame.smoothing_sigma == 2.5
    for bad in ("smooth", True, -1.0, float("nan")):
        with pytest.raises((TypeError, ValueError), match="smoothing_sigma"):
            DepthProposalGenerator(smoothing_sigma=bad)


def test_intrinsics_reach_the_proposal_generator():
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes import Intrinsics

    depth, camera, *_ = _table_with_objects()
    rgb = np.full(depth.shape + (3,), 128, np.uint8)
    model = ZISVFM(PipelineConfig(backend="standin", standin_options={"proposals_points_per_side": 8}),
                   verbose=False)
    K = np.array([[300.0, 0.0, 160.0], [0.0, 310.0, 120.0], [0.0, 0.0, 1.0]])
    for given in (K, (300.0, 310.0, 160.0, 120.0), Intrinsics(300.0, 310.0, 160.0, 120.0)):
        model.segment(rgb, depth, intrinsics=given)
        used = model.backends.proposals.last_frame.intrinsics
        assert isinstance(used, Intrinsics) and (used.fx, used.fy, used.cx, used.cy) == (300.0, 310.0, 160.0, 120.0)
    model.segment(rgb, depth)
    assert model.backends.proposals.last_frame.intrinsics.defaulted
    with pytest.raises(TypeError, match="intrinsics"):
        model.segment(rgb, depth, intrinsics="570")
    with pytest.raises(ValueError, match="intrinsics"):
        model.segment(rgb, depth, intrinsics=(1.0, 2.0))


def test_default_intrinsics_scale_with_the_image():
    from zisvfm_lite.scenes import Intrinsics
    from zisvfm_lite.camera import as_intrinsics

    full, half = as_intrinsics(None, (480, 640)), as_intrinsics(None, (240, 320))
    assert (full.fx, full.fy, full.cx, full.cy) == (570.0, 570.0, 319.5, 239.5) and full.defaulted
    assert (half.fx, half.fy, half.cx, half.cy) == (285.0, 285.0, 159.5, 119.5)
    assert as_intrinsics(Intrinsics(500.0, 500.0, 1.0, 2.0), (4, 4)).fx == 500.0
    with pytest.raises(ValueError, match="intrinsics"):
        as_intrinsics(np.eye(2), (4, 4))


# ----------------------------------------------------------------- what the lessons show (issue 29)
# Each test measures, on the bundled scene a lesson uses, the phenomenon the lesson is about, so a
# later change to the stand-ins or the scenes that hides it fails here.

@pytest.fixture(scope="module")
def floor_clutter_proposals():
    """Lesson 01's stage 1: the stand-in generator on ``floor_clutter``."""
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes import bundled_scenes

    scene = {s.name: s for s in bundled_scenes()}["floor_clutter"]
    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    _, records, raw = model.propose(scene.depth)
    return model, records, raw


def test_lesson01_each_sam_filter_rejects_proposals(floor_clutter_proposals):
    """Predicted-IoU and stability filters each reject masks, and the narrowest pass is not ~1."""
    model, records, _ = floor_clutter_proposals
    gen = model.backends.proposals
    statuses = {d.status for d in gen.last_point_details}
    assert {"low quality", "unstable", "kept"} <= statuses
    unstable = [d for d in gen.last_point_details if d.status == "unstable"]
    assert any(d.stability < gen.stability_score_thresh - 0.02 for d in unstable)   # not a knife edge
    kept = [r["stability_score"] for r in records]
    assert min(kept) >= gen.stability_score_thresh and min(kept) < 0.99             # measured 0.971


def test_lesson01_part2_has_overlaps_to_subtract(floor_clutter_proposals):
    """Algorithm 1, Part 2: the masks that survive Part 1 overlap, and Part 2 makes them disjoint."""
    from zisvfm_lite.algorithms.independent_masks import find_union_masks, make_masks_independent

    model, _, raw = floor_clutter_proposals
    c = model.config
    report = find_union_masks(raw, c.iou_threshold, c.max_combination)
    survivors = raw[list(report.kept_indices)]
    assert int((survivors.sum(axis=0) > 1).sum()) >= 500                        # measured 2651 px
    independent = make_masks_independent(raw, c.iou_threshold, c.max_combination)
    assert int(independent.sum(axis=0).max()) == 1


@pytest.mark.xfail(strict=True, reason="issue 29: no union in floor_clutter has its best combination IoU in "
                                       "(0.6, 0.8). A row of touching boxes whose members were proposed only in part "
                                       "gave 0.638, but the stand-in's masks there changed with the SIMD kernels "
                                       "(0.626 with baseline kernels), so the row was taken out again")
def test_lesson01_theta_changes_the_unions(floor_clutter_proposals):
    """Lesson 01's slider: the number of union masks Part 1 removes changes for some theta in [0.6, 0.8]."""
    from zisvfm_lite.algorithms.independent_masks import find_union_masks

    model, _, raw = floor_clutter_proposals
    k_max = model.config.max_combination
    counts = [len(find_union_masks(raw, t, k_max).union_indices) for t in (0.6, 0.7, 0.8)]
    assert len(set(counts)) > 1


def test_lesson02_tau_changes_the_split_at_three_values():
    """Lesson 02's slider: the kept / removed split changes at >= 3 tau values in (0.2, 0.7).

    The bounded keys (``KEY_BOUND``) put the objects at 0.22-0.29 and the background at 0.61 / 0.89
    (measured); with unbounded keys the objects scored 0.02-0.06 and tau changed nothing in (0.07, 0.59)."""
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes import bundled_scenes

    scene = {s.name: s for s in bundled_scenes()}["tabletop_stacked"]
    scores = np.asarray(ZISVFM(PipelineConfig(backend="standin"), verbose=False).segment(scene.rgb, scene.depth).scores)
    inside = np.unique(np.round(scores[(scores > 0.2) & (scores < 0.7)], 2))
    assert len(inside) >= 3


def test_lesson06_sam_rgb_baseline_over_segments():
    """SAM (RGB) cuts objects at colour and texture edges: many more masks than objects, and a
    lower overlap F than SAM (Depth) (paper Sec. IV-C-1: over-segmentation, lower precision)."""
    from zisvfm_lite.evaluation import evaluate_frame
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM
    from zisvfm_lite.reproduce.runner import predict_frame
    from zisvfm_lite.scenes import bundled_scenes

    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    f = {"sam-rgb": [], "sam-depth": []}
    for s in bundled_scenes():
        for method in f:
            labels, extras = predict_frame(model, method, s)
            f[method].append(evaluate_frame(labels, np.asarray(s.labels))["overlap_f"])
            if method == "sam-rgb":
                assert extras["counts"]["final"] >= 2 * s.num_objects, s.name          # measured >= 2.8 x
    assert np.mean(f["sam-depth"]) >= np.mean(f["sam-rgb"]) + 0.2
