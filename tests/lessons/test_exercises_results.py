"""The coding exercises of lessons 04-07 (``zisvfm_lite.lessons.exercises_results``) work.

For every exercise: the filled-in cell of the solutions notebook passes its check, the lesson's
untouched stub fails it, and each common mistake, planted into the solution's own source by one
edit, gets its own hint. The cells run in the namespace the notebooks' set-up cell gives
(``np`` and ``linear_sum_assignment``).
"""
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from tests.support.exercise_cells import exercise_cells, plant, run_cell, solution_cell
from zisvfm_lite.lessons import check, verdict

LESSONS = {"04": "04_evaluation.ipynb", "05": "05_ablations.ipynb", "06": "06_reproduce_the_paper.ipynb",
           "07": "07_from_masks_to_grasps.ipynb"}
#: The exercise's function name in its cell.
NAMES = {"04.3": "f_at_075", "04.4": "greedy_match", "05.2": "keep_flags", "05.3": "best_tau",
         "06.2": "difference", "06.3": "dataset_means", "07.2": "project", "07.3": "point_map"}

#: (exercise, [(old, new), ...] edits of the solution's source, words of the hint it must get).
MISTAKES = [
    ("04.3", [("maximize=True", "maximize=False")], "minimises by default"),
    ("04.3", [("> 0.75", ">= 0.75")], "F = 0.75 exactly"),
    ("04.3", [("/ F.shape[0]", "/ F.shape[1]")], "a share of all ground-truth objects"),
    ("04.3", [("/ F.shape[0]", "/ len(rows)")], "a share of all ground-truth objects"),
    ("04.3", [("/ F.shape[0]", "/ F.shape[0] * 100")], "a percentage"),
    ("04.4", [("return np.array(rows), np.array(cols)", "return np.array(cols), np.array(rows)")],
     "rows and columns swapped"),
    ("04.4", [("F[j, :] = F[:, i] = -np.inf", "F[j, :] = -np.inf")], "a prediction was matched twice"),
    ("04.4", [("F[j, :] = F[:, i] = -np.inf", "F[:, i] = -np.inf")], "a ground-truth object was matched twice"),
    ("04.4", [("np.argmax(F)", "np.argmin(F)"), ("= -np.inf", "= np.inf")], "smallest F first"),
    ("05.2", [("return scores <= tau", "return scores > tau")], "you kept the background"),
    ("05.2", [("return scores <= tau", "return scores < tau")], "score equals tau was removed"),
    ("05.2", [("return scores <= tau", "return ~(scores > tau)")], "NaN score"),
    ("05.3", [("return taus[int(np.argmax(values))]", "return max(values)")], "returned the best figure"),
    ("05.3", [("sorted(sweep)", "sorted(sweep, reverse=True)")], "the largest tau won"),
    ("05.3", [("sorted(sweep)", "list(sweep)")], "not listed in increasing order"),
    ("05.3", [("sweep[tau][key]", 'sweep[tau]["overlap_f"]')], "another metric was maximised"),
    ("06.2", [("100 * ours[k] - paper[k]", "paper[k] - 100 * ours[k]")], "the paper minus ours"),
    ("06.2", [("100 * ours[k] - paper[k]", "ours[k] - paper[k]")], "multiply ours by 100"),
    ("06.2", [("100 * ours[k] - paper[k]", "ours[k] - paper[k] / 100")], "in percentage points"),
    ("06.2", [("for k in ours if k in paper", "for k in ours")], "compare only the metrics both rows have"),
    ("06.3", [("np.mean([r[k] for r in records])",
               "np.average([r[k] for r in records], weights=[r['n_gt'] for r in records])")],
     "weighted by their objects"),
    ("06.3", [("    return means", "    P, R = means['overlap_precision'], means['overlap_recall']\n"
                                   "    means['overlap_f'] = 2 * P * R / (P + R)\n    return means")],
     "computed from the mean P and R"),
    ("07.2", [("[fx * X / Z + cx, fy * Y / Z + cy]", "[fy * Y / Z + cy, fx * X / Z + cx]")], "(v, u) returned"),
    ("07.2", [("fx * X / Z + cx, fy * Y / Z + cy", "fx * X + cx, fy * Y + cy")], "divide by the depth"),
    ("07.2", [("+ cx", "- cx"), ("+ cy", "- cy")], "the principal point was subtracted"),
    ("07.2", [("+ cx", "+ cx + 0.5"), ("+ cy", "+ cy + 0.5")], "off by half a pixel"),
    ("07.2", [("fx * X / Z + cx, fy * Y / Z", "fy * X / Z + cx, fx * Y / Z")], "f_x and f_y swapped"),
    ("07.3", [("depth_mm / 1000.0", "depth_mm")], "millimetres"),
    ("07.3", [("K[0, 2], K[1, 2]", "K[1, 2], K[0, 2]")], "c_x and c_y swapped"),
    ("07.3", [("v, u = np.mgrid", "u, v = np.mgrid")], "u and v swapped"),
    ("07.3", [("(u - cx)", "(u + 1 - cx)"), ("(v - cy)", "(v + 1 - cy)")], "off by one pixel"),
    ("07.3", [("fx, fy, cx, cy = K[0, 0], K[1, 1]", "fx, fy, cx, cy = K[1, 1], K[0, 0]")], "f_x and f_y swapped"),
]


def _namespace() -> dict:
    """What the notebooks' set-up cell imports, and the exercise cells use."""
    return {"np": np, "linear_sum_assignment": linear_sum_assignment}


def _answer(source: str, exercise_id: str):
    return run_cell(source, _namespace())[NAMES[exercise_id]]


def test_every_lesson_has_its_exercises_in_its_solutions_and_a_checker_for_each():
    for number, lesson in LESSONS.items():
        stubs = exercise_cells(lesson)
        assert len(stubs) >= 2, f"{lesson}: {len(stubs)} coding exercises"
        assert set(stubs) == set(exercise_cells(f"solutions/{number}_solutions.ipynb")), lesson
        assert set(stubs) == {i for i in NAMES if i.startswith(number)}, lesson
        for exercise_id, source in stubs.items():
            first = source.splitlines()[0]
            assert f"# exercise {exercise_id}" in first and f"def {NAMES[exercise_id]}(" in first, first
            solution_first = solution_cell(exercise_id).splitlines()[0]
            assert solution_first == first, f"{exercise_id}: the solution's first line differs"


@pytest.mark.parametrize("exercise_id", sorted(NAMES))
def test_the_solution_passes_its_check(exercise_id):
    passed, line = verdict(exercise_id, _answer(solution_cell(exercise_id), exercise_id))
    assert passed, line
    assert line.startswith(f"{exercise_id}: passed on ") and "random ones" in line and len(line) <= 100, line


@pytest.mark.parametrize("exercise_id", sorted(NAMES))
def test_the_untouched_stub_fails_its_check_and_check_does_not_raise(exercise_id, capsys):
    stub = exercise_cells(LESSONS[exercise_id[:2]])[exercise_id]
    assert check(exercise_id, _answer(stub, exercise_id)) is None   # prints, never raises
    assert capsys.readouterr().out.startswith(f"{exercise_id}: not yet - ")


@pytest.mark.parametrize("exercise_id, edits, hint", MISTAKES,
                         ids=[f"{m[0]}-{m[2].split()[0]}-{k}" for k, m in enumerate(MISTAKES)])
def test_a_planted_mistake_gets_its_own_hint(exercise_id, edits, hint):
    source = plant(solution_cell(exercise_id), edits)
    passed, line = verdict(exercise_id, _answer(source, exercise_id))
    assert not passed and hint in line, line
    others = [h for e, _, h in MISTAKES if e == exercise_id and h != hint]
    assert not any(h in line for h in others), f"{line!r} also names another mistake"


def test_an_answer_that_raises_becomes_a_hint():
    def broken(F):
        raise IndexError("index 9 is out of bounds")

    passed, line = verdict("04.3", broken)
    assert not passed and "IndexError: index 9 is out of bounds" in line


def test_the_random_inputs_are_the_same_on_every_call():
    from zisvfm_lite.lessons.checking import rng_of
    from zisvfm_lite.lessons.exercises_results import random_frame

    first, again = random_frame(rng_of("04.3")), random_frame(rng_of("04.3"))
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    assert not np.array_equal(random_frame(rng_of("06.3"))[0], first[0])
