"""The saved lessons do not depend on the CPU: re-executed with numpy's, OpenCV's and torch's
optional SIMD kernels switched off (baseline kernels only), every notebook prints exactly the
text that is committed (nbval compares it cell by cell, with the same sanitizer as ./kit test).

The default-dispatch comparison is the nbval run of ``./kit test`` itself; this is the second
one. It runs in a subprocess because the kernels are chosen when numpy / OpenCV / torch load.
"""
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.simd import baseline_kernel_env, dispatched_features

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"


def test_baseline_env_switches_the_optional_kernels_off():
    features = dispatched_features()
    env = baseline_kernel_env(features)
    probe = ("import cv2, torch\n"
             "from numpy._core._multiarray_umath import __cpu_dispatch__ as d, __cpu_features__ as f\n"
             f"print([k for k in d if f[k]], [i for i in {features['opencv']!r} if cv2.checkHardwareSupport(i)],"
             " torch.backends.cpu.get_cpu_capability())")
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["[]", "[]", "DEFAULT"], out.stdout
    assert out.stderr == "", out.stderr  # no "unknown CPU feature" warnings leak into the lessons


@pytest.mark.skipif(not any(NOTEBOOKS.glob("[0-9][0-9]_*.ipynb")), reason="no lessons in this checkout")
def test_lessons_print_the_same_text_with_baseline_kernels_only():
    env = baseline_kernel_env()
    command = [sys.executable, "-m", "pytest", str(NOTEBOOKS), "--nbval", "--nbval-current-env",
               "--nbval-sanitize-with", str(NOTEBOOKS / "nbval_sanitize.cfg"), "--nbval-cell-timeout", "600",
               "-q", "-p", "no:cacheprovider", "-x"]
    out = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    assert out.returncode == 0, "lessons differ with baseline SIMD kernels:\n" + out.stdout[-6000:]
