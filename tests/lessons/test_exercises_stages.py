"""The coding exercises of lessons 00-03 work: every solution passes its check, every untouched
stub fails it, and each common mistake, planted by changing the solution's code, gets its own hint.

The planted mistakes edit the solutions notebook's cell (old text -> new text), so the edit fails
loudly if the solution changes under it.
"""
import ast
import json

import matplotlib
import numpy as np
import pytest
from scipy.spatial.distance import cdist

from tests.support.exercise_cells import NOTEBOOKS, exercise_cells, plant, run_cell, solution_cell
from zisvfm_lite.lessons import verdict

LESSONS = {"00": "00_overview_and_data.ipynb", "01": "01_stage1_proposals.ipynb",
           "02": "02_stage2_background_removal.ipynb", "03": "03_stage3_point_prompts.ipynb"}
#: The function each exercise asks for.
ANSWERS = {"00.2": "objects_and_holes", "00.3": "ocid_to_instances", "01.2": "box_nms",
           "01.3": "released_colouring", "02.2": "textbook_entropy", "02.3": "pixel_scores",
           "03.2": "kmedoids_cost", "03.3": "random_points"}

_BY_APPEARANCE = """order = list(dict.fromkeys(objects[objects > 0].tolist()))
    return np.select([objects == v for v in order], list(range(1, len(order) + 1)), 0)"""
_OCID_RETURN = "return np.where(objects > 0, np.searchsorted(ids, objects) + 1, 0)"
_NMS_AREA = "area = (x1 - x0) * (y1 - y0)"
_RELEASED_X = "x = (values - values.min()) / (values.max() - values.min())"
_PIXEL_MEAN = "scores[i] = S_cos[ys // K, xs // K].mean()"

#: exercise id -> [(a phrase of the hint it must get, [(old, new) edits of the solution])].
MISTAKES = {
    "00.2": [("label 0 is 'not an object'", [("np.unique(labels[labels > 0])", "np.unique(labels)")]),
             ("not the largest one", [("len(np.unique(labels[labels > 0]))", "int(labels.max())")]),
             ("multiply the fraction of holes by 100", [("100.0 * np.mean(depth == 0)", "np.mean(depth == 0)")]),
             ("not a NaN", [("np.mean(depth == 0)", "np.mean(np.isnan(depth))")])],
    "00.3": [("label 2 is the table", [('[0, 1] if sequence == "floor" else [0, 1, 2]', "[0, 1]")]),
             ("in a floor sequence label 2 is an object",
              [('[0, 1] if sequence == "floor" else [0, 1, 2]', "[0, 1, 2]")]),
             ("renumber the objects that remain", [(_OCID_RETURN, "return objects")]),
             ("subtracting a constant leaves gaps",
              [(_OCID_RETURN, "return np.where(objects > 0, objects - len(background) + 1, 0)")]),
             ("not in the order they appear", [(_OCID_RETURN, _BY_APPEARANCE)]),
             ("keep 0 for the background yourself",
              [(_OCID_RETURN, "return np.unique(objects, return_inverse=True)[1].reshape(raw.shape)")])],
    "01.2": [("not in input order", [('np.argsort(-scores, kind="stable")', "range(len(boxes))")]),
             ("return the kept indices in that order", [("return np.array(keep)", "return np.sort(keep)")]),
             ("with no + 1", [(_NMS_AREA, "area = (x1 - x0 + 1) * (y1 - y0 + 1)"),
                              ("x0[k]), 0, None)", "x0[k]) + 1, 0, None)"),
                              ("y0[k]), 0, None)", "y0[k]) + 1, 0, None)")]),
             ("an equal IoU keeps it", [("iou > iou_threshold", "iou >= iou_threshold")]),
             ("a box that was suppressed suppresses nothing",
              [("keep = []", "keep, seen = [], []"), ("k = np.array(keep, dtype=int)", "k = np.array(seen, dtype=int)"),
               ("        if not np.any", "        seen.append(int(i))\n        if not np.any")])],
    "01.3": [("not 'viridis'", [('"inferno"', '"viridis"')]),
             ("the inverse depth", [("1.0 / (depth + 1e-6)", "depth")]),
             ("the holes (value 0) included",
              [(_RELEASED_X, "v = values[depth > 0]\n"
                             "    x = np.clip((values - v.min()) / (v.max() - v.min()), 0, 1)")]),
             ("not the 1-99 percentiles",
              [(_RELEASED_X, "lo, hi = np.percentile(values, [1, 99])\n"
                             "    x = np.clip((values - lo) / (hi - lo), 0, 1)")]),
             ("truncate, do not round", [("(inferno(x) * 255)", "np.round(inferno(x) * 255)")]),
             ("return uint8 colours", [(".astype(np.uint8)", "")])],
    "02.2": [("use np.log2, not the natural log", [("np.log2", "np.log")]),
             ("normalise each head's row", [("P = A / A.sum(axis=1, keepdims=True)", "P = A")]),
             ("not over the heads (axis=0)", [("A.sum(axis=1, keepdims=True)", "A.sum(axis=0, keepdims=True)")]),
             ("no epsilon", [("    terms = np.zeros_like(P)", "    P = P + 1e-10\n    terms = np.zeros_like(P)")]),
             ("leave out the zero probabilities",
              [("    return -terms.sum(axis=1)", "    return -(P * np.log2(P)).sum(axis=1)")]),
             ("one entropy per head", [("return -terms.sum(axis=1)", "return -terms.sum(axis=0)")])],
    "02.3": [("its score is NaN (not 0)", [("np.full(len(masks), np.nan)", "np.zeros(len(masks))")]),
             ("not [x // K, y // K]", [("S_cos[ys // K, xs // K]", "S_cos[xs // K, ys // K]")]),
             ("not over the patches it touches",
              [(_PIXEL_MEAN, "p = np.unique(np.stack([ys // K, xs // K], 1), axis=0)\n"
                             "            scores[i] = S_cos[p[:, 0], p[:, 1]].mean()")]),
             ("majority reading", [("    scores = np.full", "    return mask_background_scores(masks, S_cos, "
                                                          "S_cos.shape, K)\n    scores = np.full")])],
    "03.2": [("not squared distances", [("d = cdist(X, X[medoids])", "d = cdist(X, X[medoids]) ** 2")]),
             ("its nearest medoid only", [("d.min(axis=1).sum()", "d.sum()")]),
             ("one distance per point", [("d.min(axis=1).sum()", "d.min(axis=0).sum()")]),
             ("not the mean", [("d.min(axis=1).sum()", "d.min(axis=1).mean()")])],
    "03.3": [("the column first", [("np.stack([xs, ys], axis=1)", "np.stack([ys, xs], axis=1)")]),
             ("draw distinct pixels", [("replace=False", "replace=True")]),
             ("sort the drawn indices", [("return pixels[np.sort(pick)]", "return pixels[pick]")]),
             ("not the global np.random.seed", [("rng = np.random.default_rng(seed)", "np.random.seed(seed)"),
                                                 ("rng.choice", "np.random.choice")])],
}


def _namespace() -> dict:
    """What the cells before an exercise have imported in its notebook."""
    from zisvfm_lite.algorithms.background import mask_background_scores
    return {"np": np, "matplotlib": matplotlib, "cdist": cdist, "mask_background_scores": mask_background_scores}


def _is_stub(source: str) -> bool:
    """Whether the cell's function body, past its docstring, is only ``...`` or ``raise NotImplementedError``."""
    body = next(n for n in ast.parse(source).body if isinstance(n, ast.FunctionDef)).body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]
    return len(body) == 1 and (ast.unparse(body[0]) in ("...", "raise NotImplementedError")
                               or ast.unparse(body[0]).startswith("raise NotImplementedError("))


def _answer(source: str, exercise_id: str):
    return run_cell(source, _namespace())[ANSWERS[exercise_id]]


@pytest.mark.parametrize("lesson", sorted(LESSONS))
def test_each_lesson_has_two_checked_stubs_and_its_solutions_fill_them(lesson):
    for path in (NOTEBOOKS / LESSONS[lesson], NOTEBOOKS / "solutions" / f"{lesson}_solutions.ipynb"):
        cells = json.loads(path.read_text())["cells"]
        stubs = [i for i, c in enumerate(cells) if "exercise" in c.get("metadata", {}).get("tags", [])]
        ids = sorted(exercise_cells(path))
        assert ids == sorted(k for k in ANSWERS if k.startswith(lesson)) and len(stubs) == len(ids) >= 2, ids
        for i in stubs:
            source = "".join(cells[i]["source"])
            exercise_id = next(k for k in ids if f"# exercise {k}" in source.splitlines()[0])
            after = "".join(cells[i + 1]["source"])
            assert cells[i + 1]["cell_type"] == "code" and f'check("{exercise_id}", {ANSWERS[exercise_id]})' in after
            assert _is_stub(source) == (path.parent.name != "solutions"), source


@pytest.mark.parametrize("exercise_id", sorted(ANSWERS))
def test_the_solution_passes_its_check(exercise_id):
    passed, line = verdict(exercise_id, _answer(solution_cell(exercise_id), exercise_id))
    assert passed and line.startswith(f"{exercise_id}: passed on the lesson's data"), line


@pytest.mark.parametrize("exercise_id", sorted(ANSWERS))
def test_the_untouched_stub_fails_its_check_without_raising(exercise_id):
    stub = exercise_cells(LESSONS[exercise_id[:2]])[exercise_id]
    passed, line = verdict(exercise_id, _answer(stub, exercise_id))
    assert not passed and "not yet" in line and ("returned None" in line or "not filled in" in line), line


@pytest.mark.filterwarnings("ignore::RuntimeWarning")   # a planted log(0) warns, as the learner's would
@pytest.mark.parametrize("exercise_id, hint, edits",
                         [(k, hint, edits) for k, planted in sorted(MISTAKES.items()) for hint, edits in planted],
                         ids=lambda v: v if isinstance(v, str) and len(v) < 40 else "")
def test_a_planted_mistake_gets_its_own_hint(exercise_id, hint, edits):
    source = plant(solution_cell(exercise_id), edits)
    passed, line = verdict(exercise_id, _answer(source, exercise_id))
    assert not passed and hint in line, line
    others = [h for h, _ in MISTAKES[exercise_id] if h != hint]
    assert not any(h in line for h in others), f"{line!r} also names another mistake"


def test_every_exercise_has_planted_mistakes_and_distinct_hints():
    assert set(MISTAKES) == set(ANSWERS)
    for exercise_id, planted in MISTAKES.items():
        hints = [hint for hint, _ in planted]
        assert len(planted) >= 2 and len(set(hints)) == len(hints), exercise_id
