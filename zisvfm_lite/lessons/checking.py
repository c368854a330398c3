"""The lessons' exercise checker: ``check("02.1", answer)`` prints "passed" or a hint, never raises.

Each coding exercise has one checker, registered under its id ("NN.k": lesson NN, exercise k) with
:func:`exercise`. A checker calls the learner's answer on the lesson's data and on fresh random
inputs, compares it with the package, and either returns what it verified (one phrase, printed
after "passed") or raises :class:`Hint` naming the likely mistake. :func:`check` turns everything
else the learner's code raises into a hint too, so Run All works with the stubs left untouched.
"""
from __future__ import annotations

from typing import Callable

_CHECKERS: dict[str, Callable] = {}


class Hint(Exception):
    """A failed check: the message tells the learner what is probably wrong."""


def exercise(exercise_id: str):
    """Register the decorated function as the checker of ``exercise_id``.

    Parameters
    ----------
    exercise_id : str
        "NN.k": exercise k of lesson NN.

    Returns
    -------
    callable
        The decorator; it returns the checker unchanged.
    """
    def register(checker: Callable) -> Callable:
        if exercise_id in _CHECKERS:
            raise ValueError(f"exercise_id: {exercise_id!r} has a checker already")
        _CHECKERS[exercise_id] = checker
        return checker
    return register


def verdict(exercise_id: str, answer) -> tuple[bool, str]:
    """Run the checker of ``exercise_id`` on ``answer`` without printing.

    Parameters
    ----------
    exercise_id : str
        The exercise's id, e.g. ``"02.1"``.
    answer : object
        The learner's answer.

    Returns
    -------
    tuple of (bool, str)
        Whether it passed, and the line :func:`check` prints.
    """
    checker = _CHECKERS.get(exercise_id)
    if checker is None:
        return False, f"{exercise_id}: no such exercise (known: {', '.join(sorted(_CHECKERS))})"
    try:
        what = checker(answer)
    except Hint as hint:
        return False, f"{exercise_id}: not yet - {hint}"
    except NotImplementedError:
        return False, f"{exercise_id}: not yet - the stub is not filled in"
    except Exception as error:  # the learner's code failed: say how, and keep Run All going
        return False, f"{exercise_id}: not yet - your code raised {type(error).__name__}: {error}"
    return True, f"{exercise_id}: passed {what}"


def check(exercise_id: str, answer) -> None:
    """Check a learner's answer to a lesson exercise and print one line: "passed ..." or a hint.

    Parameters
    ----------
    exercise_id : str
        The exercise's id as the lesson gives it, e.g. ``"02.1"``.
    answer : object
        What the exercise asks for, usually the learner's function.

    Notes
    -----
    Returns nothing, so a check cell shows only its line; it never raises: a failing answer prints
    its hint instead. :func:`verdict` gives the result without printing.
    """
    print(verdict(exercise_id, answer)[1])
