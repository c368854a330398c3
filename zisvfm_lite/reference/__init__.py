"""Reference oracles: deliberately slow, literal transcriptions that the fast code is checked against.

  algorithm1_oracle  Algorithm 1 ("Make Masks Independent") line by line, as the pseudocode reads
  uois_reference     the UOIS-Net evaluation protocol, pair by pair

The tests compare the package's implementations with them, and the benchmarks
(``python -m zisvfm_lite bench algorithm1 evaluation``) time them; they are part of the package,
so neither needs the checkout's ``tests/`` folder. Not for production use: they are slow on purpose.
"""
