"""What the tests and benchmarks check the package against; none of it is part of the package.

  algorithm1_oracle         Algorithm 1 ("Make Masks Independent") line by line, as the pseudocode reads
  uois_reference            the UOIS-Net evaluation protocol, pair by pair
  official_dinov2_reference the released code's DINOv2 forward (attention and keys)
  tiny_models               tiny random SAM (official builder, real or 32-wide decoder) and timm DINOv2
  tiny_sam2_dinov3          tiny random SAM 2.1 (official config, shrunk) and timm DINOv3
  backend_contract          the checks every backend of a pipeline stage must pass
  docstyle                  the numpydoc checker run over the package
  exercise_cells            reading and running the lessons' exercise cells
  simd                      environment variables that force baseline CPU kernels

The oracles are slow on purpose: literal transcriptions that the fast code is checked against.
"""
