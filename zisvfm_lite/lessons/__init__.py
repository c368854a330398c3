"""What the lessons call beyond the method itself: the exercise checker.

``check("NN.k", answer)`` checks the learner's answer to exercise k of lesson NN
(:mod:`zisvfm_lite.lessons.checking`); the checkers of each lesson are registered by the
modules imported below.
"""
from .checking import Hint, check, exercise, verdict
from . import exercises_stages  # noqa: E402,F401 - registers the checkers of lessons 00-03
from . import exercises_results  # noqa: E402,F401 - registers the checkers of lessons 04-07
