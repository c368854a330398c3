"""Tests of the UOIS evaluation protocol (zisvfm_lite.evaluation).

Checks: hand-computed frames, the standard code's edge cases, invariances (label ids,
swapped roles), input validation, and agreement with the pair-by-pair reference transcription
(tests/support/uois_reference.py) on random, touching, many-object and real frames.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from zisvfm_lite.evaluation import (
    METRIC_KEYS,
    RESULT_KEYS,
    boundary_radius,
    evaluate_dataset,
    evaluate_frame,
    f_measure,
    outer_contour_map,
    summarize,
)
from zisvfm_lite.constants import shared_samples_dir
from tests.support.uois_reference import reference_metrics

SAMPLES = shared_samples_dir()


# ----------------------------------------------------------------------------------------
# Frame generators
# ----------------------------------------------------------------------------------------

def ellipse_scene(rng, height, width, n_objects):
    """Random filled ellipses painted in order: later ones occlude (and touch) earlier ones."""
    labels = np.zeros((height, width), np.int32)
    for k in range(1, n_objects + 1):
        centre = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        axes = (int(rng.integers(3, max(4, width // 6))), int(rng.integers(3, max(4, height // 6))))
        cv2.ellipse(labels, centre, axes, float(rng.uniform(0, 180)), 0, 360, k, -1)
    return labels.astype(np.int64)


def perturbed(rng, gt, id_range=10_000):
    """A plausible prediction: per object grown/shrunk, shifted, sometimes dropped; random ids."""
    pred = np.zeros_like(gt)
    for value in np.unique(gt[gt > 0]):
        mask = (gt == value).astype(np.uint8)
        draw = rng.random()
        if draw < 0.1:
            continue  # missed object
        size = int(rng.integers(1, 6))
        kernel = np.ones((size, size), np.uint8)
        mask = cv2.dilate(mask, kernel) if draw < 0.5 else cv2.erode(mask, kernel)
        mask = np.roll(mask, tuple(int(s) for s in rng.integers(-4, 5, 2)), axis=(0, 1))
        pred[mask > 0] = rng.integers(1, id_range)
    if rng.random() < 0.5:  # a spurious object
        y, x = int(rng.integers(0, gt.shape[0] - 5)), int(rng.integers(0, gt.shape[1] - 5))
        pred[y:y + 5, x:x + 5] = id_range + 1
    return pred


def voronoi(rng, height, width, n_cells):
    """A partition of the whole image into touching cells (every object touches others)."""
    seeds = rng.uniform(0, 1, (n_cells, 2)) * [height, width]
    yy, xx = np.mgrid[0:height, 0:width]
    dist = (yy[..., None] - seeds[:, 0]) ** 2 + (xx[..., None] - seeds[:, 1]) ** 2
    return dist.argmin(-1).astype(np.int64) + 1


def assert_matches_reference(pred, gt, tol=1e-9):
    ours, ref = evaluate_frame(pred, gt), reference_metrics(pred, gt)
    assert ours["n_pred"] == ref["n_pred"] and ours["n_gt"] == ref["n_gt"]
    for key in METRIC_KEYS:
        assert ours[key] == pytest.approx(ref[key], abs=tol), (key, ours[key], ref[key])
    return ours


# ----------------------------------------------------------------------------------------
# Hand-computed frames
# ----------------------------------------------------------------------------------------

def two_squares():
    """10x10 frame; tolerance radius = ceil(0.003 * sqrt(200)) = 1 (disk(1) is a plus sign).

    ground truth: A (id 1) rows 1-4, cols 1-4 (16 px); B (id 2) rows 5-8, cols 5-8 (16 px)
    prediction:   7 rows 1-4, cols 1-3 (12 px, inside A); 9 rows 5-8, cols 3-8 (24 px, B + 8 px)
    """
    gt = np.zeros((10, 10), np.int64)
    gt[1:5, 1:5] = 1
    gt[5:9, 5:9] = 2
    pred = np.zeros((10, 10), np.int64)
    pred[1:5, 1:4] = 7
    pred[5:9, 3:9] = 9
    return pred, gt


def test_two_squares_by_hand():
    # Pairs: (A, 7): tp 12, P 1, R 3/4, F 6/7; (B, 9): tp 16, P 2/3, R 1, F 4/5; the other two
    # pairs are disjoint. Hungarian: (A, 7), (B, 9).
    # Overlap: P = (12 + 16) / (12 + 24) = 7/9, R = 28 / 32 = 7/8, F = 2PR/(P+R) = 14/17.
    # F@.75: 6/7 and 4/5 both exceed 0.75 -> 2/2 = 1.
    # Boundaries (outer contour = rectangle perimeter): |A| = |B| = 12, |7| = 10, |9| = 16.
    #   7 vs A: all 10 pixels of 7's perimeter are on or next to A's; all 12 of A's likewise.
    #   9 vs B: of 9's 16 perimeter pixels, column 3 (rows 5-8) is 2 px from B's -> 12 hits;
    #           every one of B's 12 pixels is on or next to 9's perimeter -> 12 hits.
    # Boundary P = (10 + 12) / (10 + 16) = 11/13, R = (12 + 12) / 24 = 1, F = 11/12.
    pred, gt = two_squares()
    result = evaluate_frame(pred, gt)
    expected = {"overlap_precision": 7 / 9, "overlap_recall": 7 / 8, "overlap_f": 14 / 17,
                "boundary_precision": 11 / 13, "boundary_recall": 1.0, "boundary_f": 11 / 12,
                "f_at_075": 1.0, "n_pred": 2, "n_gt": 2}
    assert set(result) == set(RESULT_KEYS)
    for key, value in expected.items():
        assert result[key] == pytest.approx(value, abs=1e-12), key
    assert_matches_reference(pred, gt)


def test_boundary_radius_and_contour():
    assert boundary_radius((10, 10)) == 1
    assert boundary_radius((480, 640)) == 3  # 0.003 * 800 = 2.4 -> 3
    assert boundary_radius((1000, 1000)) == 5  # 4.24 -> 5
    ring = np.zeros((7, 7), bool)
    ring[1:6, 1:6] = True
    ring[3, 3] = False  # a hole: its border is not an outer contour
    expected = np.zeros((7, 7), bool)
    expected[1:6, 1:6] = True
    expected[2:5, 2:5] = False
    np.testing.assert_array_equal(outer_contour_map(ring), expected)


def test_f_zero_pair_keeps_its_boundary_hits():
    # One gt block (rows 2-5, cols 1-3) and one prediction right next to it (cols 4-6): the
    # Hungarian method must pair them although they do not overlap (F = 0). Overlap figures
    # are 0; the protocol still counts their boundary contact: column 4 of the prediction's
    # perimeter (4 of its 10 px) lies next to column 3 of the gt's (4 of its 10 px), r = 1.
    gt = np.zeros((10, 10), np.int64)
    gt[2:6, 1:4] = 1
    pred = np.zeros((10, 10), np.int64)
    pred[2:6, 4:7] = 1
    result = evaluate_frame(pred, gt)
    assert result["overlap_precision"] == result["overlap_recall"] == result["overlap_f"] == 0.0
    assert result["f_at_075"] == 0.0
    assert result["boundary_precision"] == pytest.approx(0.4)
    assert result["boundary_recall"] == pytest.approx(0.4)
    assert result["boundary_f"] == pytest.approx(0.4)
    assert_matches_reference(pred, gt)


def test_f_at_075_is_strict():
    # A 4-px gt block against a 4-px prediction with 3 px on it: P = R = 3/4, so F is exactly
    # 0.75, which the protocol's strict "F > 0.75" does not count.
    gt = np.zeros((6, 6), np.int64)
    gt[1:3, 1:3] = 1
    pred = np.zeros((6, 6), np.int64)
    pred[1:3, 1] = 5
    pred[1, 2] = 5
    pred[4, 4] = 5  # 4 px, 3 of them on the gt block
    result = evaluate_frame(pred, gt)
    assert result["overlap_f"] == 0.75
    assert result["f_at_075"] == 0.0
    pred[4, 4] = 0
    pred[2, 2] = 5  # now perfect
    assert evaluate_frame(pred, gt)["f_at_075"] == 1.0


def test_f_at_075_counts_ground_truth_objects():
    # One prediction covering two gt objects: only one can be matched -> F@.75 <= 1/2.
    gt = np.zeros((20, 20), np.int64)
    gt[2:10, 2:10] = 3
    gt[2:10, 10:12] = 17
    pred = (gt > 0).astype(np.int64) * 4
    result = assert_matches_reference(pred, gt)
    # (3, 4): tp 64, P 64/80, R 1, F = 2*0.8/1.8 = 0.888... > 0.75; 17 is unmatched.
    assert result["f_at_075"] == 0.5
    assert result["overlap_precision"] == pytest.approx(64 / 80)
    assert result["overlap_recall"] == pytest.approx(64 / 80)


def test_f_measure_helper():
    assert f_measure(0.0, 0.0) == 0.0
    assert f_measure(1.0, 0.5) == pytest.approx(2 / 3)
    np.testing.assert_allclose(f_measure(np.array([0.5, 0.0]), np.array([0.5, 0.0])), [0.5, 0.0])


# ----------------------------------------------------------------------------------------
# Protocol properties and edge cases
# ----------------------------------------------------------------------------------------

def test_perfect_prediction_gives_all_ones():
    gt = ellipse_scene(np.random.default_rng(3), 120, 160, 12)
    result = evaluate_frame(gt, gt)
    assert all(result[k] == 1.0 for k in METRIC_KEYS)
    partition = voronoi(np.random.default_rng(4), 60, 80, 9)
    result = evaluate_frame(partition * 5 + 2, partition)  # same objects, other ids
    assert all(result[k] == 1.0 for k in METRIC_KEYS)


@pytest.mark.parametrize("case, expected", [
    ("no_prediction", dict(overlap_precision=1.0, overlap_recall=0.0, overlap_f=0.0,
                           boundary_precision=1.0, boundary_recall=0.0, boundary_f=0.0,
                           f_at_075=0.0, n_pred=0, n_gt=2)),
    ("no_ground_truth", dict(overlap_precision=0.0, overlap_recall=1.0, overlap_f=0.0,
                             boundary_precision=0.0, boundary_recall=1.0, boundary_f=0.0,
                             f_at_075=0.0, n_pred=2, n_gt=0)),
    ("neither", dict(overlap_precision=1.0, overlap_recall=1.0, overlap_f=1.0,
                     boundary_precision=1.0, boundary_recall=1.0, boundary_f=1.0,
                     f_at_075=1.0, n_pred=0, n_gt=0)),
])
def test_edge_cases(case, expected):
    objects, empty = two_squares()[1], np.zeros((10, 10), np.int64)
    pred, gt = {"no_prediction": (empty, objects), "no_ground_truth": (objects, empty),
                "neither": (empty, empty)}[case]
    assert evaluate_frame(pred, gt) == expected
    assert reference_metrics(pred, gt) == expected


def test_label_ids_do_not_matter():
    rng = np.random.default_rng(11)
    gt = ellipse_scene(rng, 96, 128, 10)
    pred = perturbed(rng, gt)
    base = evaluate_frame(pred, gt)

    def relabel(labels, new_ids):
        ids = np.unique(labels[labels > 0])
        out = np.zeros_like(labels)
        for old, new in zip(ids, new_ids[: len(ids)]):
            out[labels == old] = new
        return out

    shuffled = rng.permutation(np.arange(1, 400))  # other order, small ids (lookup-table path)
    huge = rng.choice(np.arange(10**9, 10**9 + 10**6), size=400, replace=False)  # np.unique path
    for new_pred, new_gt in [(relabel(pred, shuffled), gt), (pred, relabel(gt, shuffled)),
                             (relabel(pred, huge), relabel(gt, huge))]:
        result = evaluate_frame(new_pred, new_gt)
        for key in RESULT_KEYS:
            assert result[key] == pytest.approx(base[key], abs=1e-12), key


def test_swapping_roles_swaps_precision_and_recall():
    pred, gt = two_squares()
    forward, backward = evaluate_frame(pred, gt), evaluate_frame(gt, pred)
    for a, b in [("overlap_precision", "overlap_recall"), ("boundary_precision", "boundary_recall")]:
        assert forward[a] == pytest.approx(backward[b])
        assert forward[b] == pytest.approx(backward[a])
    assert forward["overlap_f"] == pytest.approx(backward["overlap_f"])


def test_background_is_only_label_zero():
    gt = np.zeros((8, 8), np.int64)
    gt[:4] = 1  # label 1 is an ordinary object here (not a "table" label)
    result = evaluate_frame(gt, gt)
    assert result["n_gt"] == 1 and result["overlap_f"] == 1.0


def test_accepted_input_types():
    pred, gt = two_squares()
    base = evaluate_frame(pred, gt)
    assert evaluate_frame(pred.astype(np.float32), gt.astype(np.uint8)) == base
    assert evaluate_frame(pred.tolist(), gt.astype(np.uint16)) == base
    assert evaluate_frame(gt > 0, gt > 0)["overlap_f"] == 1.0


@pytest.mark.parametrize("pred, gt, name", [
    (np.zeros((10, 10)), np.zeros((10, 12)), "ground_truth"),
    (np.full((4, 4), 1.5), np.zeros((4, 4)), "prediction"),
    (np.zeros((4, 4)), np.full((4, 4), -1), "ground_truth"),
    (np.zeros((2, 4, 4)), np.zeros((4, 4)), "prediction"),
    (np.zeros((4, 4)), np.zeros((4, 4, 1)), "ground_truth"),
    (np.zeros((4, 4)), np.array([[np.nan]] * 4 * 4).reshape(4, 4), "ground_truth"),
    (None, np.zeros((4, 4)), "prediction"),
    (np.zeros((0, 4)), np.zeros((0, 4)), "prediction"),
])
def test_bad_input_names_the_argument(pred, gt, name):
    with pytest.raises(ValueError, match=name):
        evaluate_frame(pred, gt)


# ----------------------------------------------------------------------------------------
# Agreement with the reference transcription
# ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(24))
def test_matches_reference_on_random_frames(seed):
    rng = np.random.default_rng(seed)
    height, width = int(rng.integers(24, 140)), int(rng.integers(24, 180))
    gt = ellipse_scene(rng, height, width, int(rng.integers(1, 16)))
    assert_matches_reference(perturbed(rng, gt), gt)


@pytest.mark.parametrize("seed", range(12))
def test_matches_reference_on_touching_partitions(seed):
    # Every object touches others and the image border; differing object counts force F = 0
    # pairs into the assignment, whose boundary contacts are counted (see the module notes).
    rng = np.random.default_rng(100 + seed)
    height, width = int(rng.integers(20, 100)), int(rng.integers(20, 120))
    gt = voronoi(rng, height, width, int(rng.integers(2, 14)))
    pred = voronoi(rng, height, width, int(rng.integers(1, 14))) * 3
    pred[:, : int(rng.integers(0, width // 3))] = 0
    assert_matches_reference(pred, gt)


@pytest.mark.parametrize("seed", range(3))
def test_matches_reference_many_objects_full_size(seed):
    rng = np.random.default_rng(1000 + seed)
    gt = ellipse_scene(rng, 480, 640, 22 + seed)
    pred = perturbed(rng, gt)
    result = assert_matches_reference(pred, gt)
    assert result["n_gt"] >= 20


def test_matches_reference_single_object_and_sparse_ids():
    gt = np.zeros((40, 50), np.int64)
    gt[5:30, 10:35] = 17
    gt[32:38, 40:48] = 3  # ids {0, 3, 17}
    pred = np.zeros_like(gt)
    pred[7:31, 12:36] = 5
    assert_matches_reference(pred, gt)
    single = np.zeros_like(gt)
    single[10:20, 10:20] = 42
    assert_matches_reference(single, gt)
    assert_matches_reference(gt, single)
    assert_matches_reference(single, single)


def test_matches_reference_holes_and_split_objects():
    gt = np.zeros((60, 60), np.int64)
    gt[5:40, 5:40] = 2
    gt[15:30, 15:30] = 0  # a hole
    gt[20:25, 20:25] = 9  # an object inside the hole
    gt[50:55, 0:60] = 4  # touches both side borders
    pred = np.zeros_like(gt)
    pred[4:38, 6:41] = 1
    pred[44:58, 2:10] = 6
    pred[44:58, 50:59] = 6  # one prediction in two far-apart pieces
    pred[19:26, 19:27] = 8
    assert_matches_reference(pred, gt)


def test_values_in_unit_interval():
    rng = np.random.default_rng(77)
    for _ in range(10):
        gt = ellipse_scene(rng, 50, 70, int(rng.integers(0, 8)))
        result = evaluate_frame(perturbed(rng, gt), gt)
        assert all(0.0 <= result[k] <= 1.0 for k in METRIC_KEYS)


def _sample_labels():
    if not SAMPLES.is_dir():
        pytest.skip("../shared/samples is not available")
    files = sorted(SAMPLES.glob("*_label.png"))
    if not files:
        pytest.skip("no sample label maps")
    return [cv2.imread(str(f), cv2.IMREAD_UNCHANGED).astype(np.int64) for f in files]


def test_matches_reference_on_real_label_maps():
    rng = np.random.default_rng(5)
    for gt in _sample_labels():
        assert all(evaluate_frame(gt, gt)[k] == 1.0 for k in METRIC_KEYS)
        assert_matches_reference(perturbed(rng, gt), gt)


# ----------------------------------------------------------------------------------------
# Data sets
# ----------------------------------------------------------------------------------------

def test_evaluate_dataset_is_the_mean_over_frames():
    pred, gt = two_squares()
    empty = np.zeros_like(gt)
    frames = [(pred, gt), (gt, gt), (empty, gt)]
    per_frame = [evaluate_frame(p, g) for p, g in frames]
    summary = evaluate_dataset(iter(frames))
    assert summary["n_frames"] == 3
    for key in RESULT_KEYS:
        assert summary[key] == pytest.approx(np.mean([r[key] for r in per_frame]))
    assert summary["overlap_f"] == pytest.approx((14 / 17 + 1 + 0) / 3)
    assert evaluate_dataset(per_frame) == summary  # per-frame dicts
    assert evaluate_dataset([per_frame[0], frames[1], frames[2]]) == summary  # mixed
    assert summarize(per_frame) == summary


def test_dataset_bad_input():
    with pytest.raises(ValueError, match="frames"):
        evaluate_dataset([])
    with pytest.raises(ValueError, match="frames"):
        evaluate_dataset([np.zeros((4, 4))])
    with pytest.raises(ValueError, match="records"):
        summarize([{"overlap_f": 1.0}])
    with pytest.raises(ValueError, match="records"):
        summarize([])
