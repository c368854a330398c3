"""Reference oracles: deliberately slow, literal transcriptions that the fast code is checked against.

  algorithm1_oracle  Algorithm 1 ("Make Masks Independent") line by line, as the pseudocode reads
  uois_reference     the UOIS-Net evaluation protocol, pair by pair

and the tiny random models of the real architectures that stand for the foundation models in
tests and benchmarks (no weights, CPU, seconds):

  tiny_models        SAM (official builder, real decoder; or a 32-wide decoder) and timm DINOv2
  tiny_sam2_dinov3  SAM 2.1 (official config, shrunk) and timm DINOv3

The tests compare the package's implementations with the oracles, and the benchmarks
(``python -m zisvfm_lite bench algorithm1 evaluation models``) time them; they are part of the package,
so neither needs the checkout's ``tests/`` folder. Not for production use: the oracles are slow on purpose.
"""
