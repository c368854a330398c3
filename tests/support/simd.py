"""Environment variables that limit numpy, OpenCV and torch to their baseline CPU kernels.

A machine picks SIMD kernels at run time (numpy's AVX-512 arctan2, OpenCV's AVX2 filters,
torch's AVX512 GEMM), and these may differ from another machine's in the last bit. Running the
same computation once with the default dispatch and once with only the baseline kernels is the
cheapest way to show that a saved result does not depend on the CPU it ran on.
"""
from __future__ import annotations

import os
import subprocess
import sys

# OpenCV's feature ids (cv::CpuFeatures) and the names its OPENCV_CPU_DISABLE variable reads.
# Only features this CPU has are named: OpenCV warns on stderr about the others.
_OPENCV_FEATURES = {6: "SSE4.1", 7: "SSE4.2", 8: "POPCNT", 9: "FP16", 10: "AVX", 11: "AVX2", 12: "FMA3",
                    13: "AVX512F", 28: "AVX_VNNI", 256: "AVX512-SKX", 257: "AVX512-COMMON",
                    260: "AVX512-CNL", 261: "AVX512-CLX", 262: "AVX512-ICL",
                    # arm64 (NEON itself is the baseline there)
                    101: "NEON_DOTPROD", 102: "NEON_FP16", 103: "NEON_BF16"}

_PROBE = """
import json
import cv2
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
print(json.dumps({"numpy": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)],
                  "opencv": [i for i in %r if cv2.checkHardwareSupport(i)]}))
"""


def dispatched_features() -> dict[str, list]:
    """The optional (above-baseline) kernels numpy and OpenCV would use on this CPU."""
    import json

    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENCV_CPU_DISABLE")}
    out = subprocess.run([sys.executable, "-c", _PROBE % (sorted(_OPENCV_FEATURES),)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def baseline_kernel_env(features: dict | None = None) -> dict[str, str]:
    """os.environ plus the variables that switch every optional kernel off."""
    features = dispatched_features() if features is None else features
    env = dict(os.environ)
    env["NPY_DISABLE_CPU_FEATURES"] = " ".join(features["numpy"])
    env["OPENCV_CPU_DISABLE"] = ",".join(_OPENCV_FEATURES[i] for i in features["opencv"])
    env["ATEN_CPU_CAPABILITY"] = "default"
    return env
