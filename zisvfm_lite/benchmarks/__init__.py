"""Benchmark modules, one per part of the kit, run by ``python -m zisvfm_lite bench``.

What the benchmarks time against lives in the package, so none needs the checkout's ``tests/``
folder: the reference oracles and the tiny random models of the real architectures are
:mod:`zisvfm_lite.reference`.
"""
