"""The kit's benchmarks: ``./kit bench [SUITE ...]`` (``python -m tests.benchmarks``) prints their figures.

One module per part of the kit (``algorithm1``, ``evaluation``, ``standins``, ``models``, and the
real architectures in ``full_size``); they time the package against the slow oracles and tiny
random models of :mod:`tests.support`. Speed targets live here, not in timed tests.
"""
from __future__ import annotations

import contextlib


@contextlib.contextmanager
def one_thread():
    """Run the enclosed code on one thread (OpenCV, torch and BLAS), so figures read as 'on one core'.

    The previous thread counts are restored on leaving.

    Yields
    ------
    None
    """
    import cv2  # deferred: the benchmarks' imports stay light until one runs
    import torch
    from threadpoolctl import threadpool_limits

    before = cv2.getNumThreads(), torch.get_num_threads()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        cv2.setNumThreads(before[0])
        torch.set_num_threads(before[1])
