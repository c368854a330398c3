"""Installing the kit into a user's own environment (issue 30): pip keeps their torch, the extras stay
optional, and the base install runs the stand-in pipeline.

``./kit`` installs the exact versions of environment.lock; ``pip install -e .`` into an existing
environment must instead take what is there whenever it satisfies pyproject.toml's lower bounds.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The modules of the optional extras (and of their own dependencies that the base never needs).
EXTRA_MODULES = ("papermill", "jupyterlab", "jupyter_core", "jupyter_client", "ipykernel", "ipywidgets",
                 "IPython", "nbformat", "nbconvert", "nbclient", "traitlets", "submitit", "sam2", "hydra",
                 "pytest", "nbval")


def _fresh_env_with_torch(tmp_path: Path, torch: str, torchvision: str) -> Path:
    """A new venv that holds a user's torch build (its distribution metadata: what pip decides on)."""
    env = tmp_path / "env"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True)
    python = env / "bin" / "python"
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               capture_output=True, text=True, check=True).stdout.strip())
    for name, version in (("torch", torch), ("torchvision", torchvision)):
        info = site / f"{name}-{version}.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
        (info / "RECORD").write_text("")
    return python


def _would_install(python: Path, target: str, report: Path) -> dict[str, str]:
    """{name: version} that ``pip install --dry-run -e target`` would install into ``python``'s environment."""
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--dry-run", "--quiet",
                    "--report", str(report), "-e", target], check=True, capture_output=True, text=True)
    return {item["metadata"]["name"].lower(): item["metadata"]["version"]
            for item in json.loads(report.read_text())["install"]}


def test_pip_install_keeps_the_users_torch_and_leaves_the_extras_out(tmp_path):
    python = _fresh_env_with_torch(tmp_path, "2.13.0+cpu", "0.28.0+cpu")  # older than the lock's, another build
    base = _would_install(python, str(ROOT), tmp_path / "base.json")
    assert "zisvfm-lite" in base and "segment-anything" in base and "timm" in base
    assert "torch" not in base and "torchvision" not in base, base
    pulled = {name for name in base if name in ("jupyterlab", "papermill", "ipywidgets", "ipykernel", "submitit",
                                                "sam2", "pytest", "nbval", "ruff")}
    assert not pulled, f"the base install pulls in optional parts: {sorted(pulled)}"
    # the same environment with the [lessons] extra: the notebooks' tools come, torch still stays
    lessons = _would_install(python, f"{ROOT}[lessons]", tmp_path / "lessons.json")
    assert {"papermill", "jupyterlab", "ipywidgets"} <= set(lessons) and "torch" not in lessons


_WITHOUT_EXTRAS = """
import importlib.abc, sys
class NotInstalled(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in %r:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, NotInstalled())
"""


def _run_without_extras(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _WITHOUT_EXTRAS % (EXTRA_MODULES,) + code], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


def test_the_base_install_runs_the_standin_pipeline_without_any_extra():
    out = _run_without_extras("""
from zisvfm_lite import ZISVFM, PipelineConfig
from zisvfm_lite.scenes.datasets import bundled_scenes
scene = bundled_scenes()[0]
result = ZISVFM(PipelineConfig(backend="standin"), verbose=False).segment(scene.rgb, scene.depth)
print("masks", len(result.final_masks), "standin", result.is_standin)
print("loaded", sorted(m for m in sys.modules if m.split(".")[0] in %r))
""" % (EXTRA_MODULES,))
    assert out.returncode == 0, out.stderr[-2000:]
    lines = out.stdout.splitlines()
    assert lines[-2].startswith("masks ") and int(lines[-2].split()[1]) > 0 and lines[-2].endswith("standin True")
    assert lines[-1] == "loaded []"


@pytest.mark.parametrize("code, extra", [
    ("from zisvfm_lite.cli import main; sys.exit(main(['run-notebooks', '--only', '00']))", "lessons"),
    ("from zisvfm_lite.cli import main; sys.exit(main(['site', '--out', '/nonexistent/site']))", "lessons"),
    ("from zisvfm_lite.reproduce.launcher import make_executor; make_executor('/tmp/x', 'local')", "cluster"),
    ("from zisvfm_lite.models.sam2 import require_sam2; require_sam2()", "sam2"),
])
def test_a_missing_extra_is_named_with_the_pip_line_that_adds_it(code, extra):
    out = _run_without_extras(code)
    assert out.returncode != 0
    message = out.stderr.strip().splitlines()[-1]
    assert f"[{extra}]" in message and "pip install" in message, out.stderr[-1500:]
