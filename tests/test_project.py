"""The kit's set-up contract: lock file, README commands, CI entry point, CLI, the ``kit`` script.

The notebook sequence itself is tested in ``tests/test_notebooks.py``.
"""
import re
import subprocess
import sys
try:
    import tomllib
except ImportError:  # Python 3.10 (requires-python >= 3.10): the same parser, as a package
    import tomli as tomllib
from pathlib import Path

from tests.package_figures import figures
from tests.support import docstyle

ROOT = Path(__file__).resolve().parents[1]


def _lock() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "environment.lock").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, sep, version = line.partition("==")
            assert sep and version, f"environment.lock: {line!r} is not pinned with =="
            pins[re.sub(r"[-_.]+", "-", name).lower()] = version
    return pins


def test_lock_pins_every_direct_requirement_within_its_bounds():
    """pyproject.toml's requirements (the base and every extra) are bounds that the lock's versions meet."""
    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    direct = project["dependencies"] + [r for extra in extras.values() for r in extra]
    assert set(extras) == {"lessons", "sam2", "cluster", "test"}
    pins = _lock()
    for text in direct:
        requirement = Requirement(text)
        if requirement.marker and not requirement.marker.evaluate():
            continue  # e.g. tomli, for Python 3.10 only
        name = re.sub(r"[-_.]+", "-", requirement.name).lower()
        assert name in pins, f"{name} is a direct requirement but not pinned in environment.lock"
        assert requirement.specifier.contains(pins[name], prereleases=True), f"{text}: the lock has {pins[name]}"
        assert not any(spec.operator == "==" for spec in requirement.specifier), f"{text}: pins belong in the lock"
    assert pins["torch"] == "2.14.1" and pins["torchvision"] == "0.29.1"
    kit = (ROOT / "kit").read_text()
    assert 'TORCH_PINS="torch==2.14.1 torchvision==0.29.1"' in kit and f'ALL_EXTRAS="{",".join(extras)}"' in kit


def test_lock_matches_installed_environment():
    """The running environment was installed from the lock: every pinned version is what is installed."""
    from importlib.metadata import PackageNotFoundError, version

    mismatched = []
    for name, pinned in _lock().items():
        try:
            if version(name) != pinned:
                mismatched.append(f"{name}: lock {pinned}, installed {version(name)}")
        except PackageNotFoundError:
            mismatched.append(f"{name}: pinned but not installed")
    assert not mismatched, mismatched


def test_readme_opens_with_the_two_commands_and_ci_calls_the_test_command():
    readme = (ROOT / "README.md").read_text().splitlines()
    block = readme[readme.index("```bash") + 1: readme.index("```")]
    assert [line.split("#")[0].strip() for line in block] == ["./kit run", "./kit test"]
    ci = (ROOT / ".ci" / "run").read_text()
    assert "./kit test" in ci and "set -e" in ci


def test_readme_is_an_entry_point_of_at_most_300_lines_with_its_sections():
    """Issue 26: what the kit is, the two commands, then lessons, models, reproduction, grasps, cluster, troubles."""
    readme = (ROOT / "README.md").read_text().splitlines()
    assert len(readme) <= 300, f"README.md has {len(readme)} lines; move long explanations where readers meet them"
    heads = [line[3:] for line in readme if line.startswith("## ")]
    wanted = ["Lessons", "Models", "Reproduction", "Grasps", "Cluster runs", "Troubleshooting"]
    assert [head for head in heads if head in wanted] == wanted, heads
    text = "\n".join(readme)
    for gone in ("python -m zisvfm_lite.reproduce", "zisvfm-lite run", "sam_model_type", "dinov2_variant",
                 "zisvfm_lite.benchmarks"):
        assert gone not in text, f"README.md still names {gone!r}"


def test_cli_lists_commands_and_rejects_unknown():
    out = subprocess.run([sys.executable, "-m", "zisvfm_lite", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and "run-notebooks" in out.stdout and "reproduce" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "zisvfm_lite", "frobnicate"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2


def test_main_job_never_writes_over_an_earlier_run(tmp_path):
    earlier = tmp_path / "run"
    earlier.mkdir()
    (earlier / "mine.txt").write_text("results a user keeps")
    out = subprocess.run([sys.executable, "-m", "zisvfm_lite", "run-notebooks", "--out", str(earlier)],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "already holds files" in out.stderr
    assert (earlier / "mine.txt").read_text() == "results a user keeps"


def test_kit_lists_its_commands():
    out = subprocess.run(["bash", str(ROOT / "kit")], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2
    for command in ("./kit run", "./kit test [PATHS]", "./kit lab", "./kit site", "./kit bench", "./kit lock",
                    "./kit shell"):
        assert command in out.stdout, command


def test_kit_bench_runs_the_benchmarks_of_the_tests_folder():
    """``./kit bench`` is ``python -m tests.benchmarks``: it names its suites and refuses others."""
    kit = (ROOT / "kit").read_text()
    assert "exec .venv/bin/python -m tests.benchmarks \"$@\"" in kit
    out = _run_python("from tests.benchmarks.__main__ import main; raise SystemExit(main(['frobnicate']))")
    assert out.returncode == 2 and "algorithm1" in out.stdout and "standins" in out.stdout


def test_tests_are_one_package_without_path_edits():
    """Test helpers live in tests/support and tests/benchmarks, imported as ``tests.x``: one conftest.py and
    no ``sys.path`` edit anywhere (issue 26)."""
    assert sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").rglob("conftest.py")) == \
        ["tests/conftest.py"] and not (ROOT / "conftest.py").exists()
    sources = [*(ROOT / "tests").rglob("*.py"), *(ROOT / "zisvfm_lite").rglob("*.py")]
    edits = [p.relative_to(ROOT).as_posix() for p in sources
             if re.search(r"sys\.path\.(insert|append)\(|sys\.path\s*\+?=", p.read_text())]
    assert not edits, edits
    assert not (ROOT / "zisvfm_lite" / "reference").exists() and not (ROOT / "zisvfm_lite" / "benchmarks").exists()


def test_tests_mirror_the_package():
    """Each folder of tests/ (besides support/ and benchmarks/) is a subpackage of zisvfm_lite, and each
    test module in it is collected under its folder's package (issue 26: a layout that mirrors the package)."""
    folders = sorted(p.name for p in (ROOT / "tests").iterdir() if p.is_dir() and p.name != "__pycache__")
    assert {"support", "benchmarks"} <= set(folders)
    for name in set(folders) - {"support", "benchmarks"}:
        assert (ROOT / "zisvfm_lite" / name / "__init__.py").exists(), f"tests/{name}/ mirrors no subpackage"
        assert (ROOT / "tests" / name / "__init__.py").exists(), f"tests/{name}/ is not a package"
        assert list((ROOT / "tests" / name).glob("test_*.py")), f"tests/{name}/ holds no tests"


def test_kit_test_runs_only_the_paths_it_is_given():
    """``./kit test PATH [pytest options]`` collects PATH only (here one test, collected not run)."""
    target = "tests/test_project.py::test_cli_lists_commands_and_rejects_unknown"
    out = subprocess.run(["bash", str(ROOT / "kit"), "test", target, "--collect-only", "-p", "no:cacheprovider"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
    collected = [line for line in out.stdout.splitlines() if "::" in line]
    assert collected == [target], out.stdout


# ----------------------------------------------------------------------------------------------
# One home per concept, no import cycles, one lazy-import mechanism, the linter
# ----------------------------------------------------------------------------------------------

def _run_python(code: str, *options: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *options, "-c", code], capture_output=True, text=True, cwd=ROOT)


def test_pipeline_defaults_are_the_constants_module():
    from zisvfm_lite import constants
    from zisvfm_lite.pipeline import PipelineConfig
    from zisvfm_lite.scenes import Intrinsics

    c = PipelineConfig()
    assert (c.tau, c.iou_threshold, c.max_combination, c.n_points, c.coverage_threshold) == \
        (constants.PAPER_TAU, constants.ALGORITHM1_THETA, constants.ALGORITHM1_K_MAX, constants.N_POINTS,
         constants.COVERAGE_THRESHOLD)
    assert (constants.PAPER_TAU, constants.ALGORITHM1_THETA, constants.ALGORITHM1_K_MAX) == (0.47, 0.8, 3)
    assert PipelineConfig.released().noise_filter_mm == constants.RELEASED_NOISE_FILTER_MM == 200.0
    i = Intrinsics()
    assert (i.fx, i.fy, i.cx, i.cy) == (570.0, 570.0, 319.5, 239.5)


def test_the_papers_numbers_are_written_once_in_the_package():
    """No numeric literal tau / default intrinsics outside constants.py (docstrings may quote them)."""
    import ast

    found = []
    for path in sorted((ROOT / "zisvfm_lite").rglob("*.py")):
        if path.name == "constants.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and type(node.value) in (int, float) \
                    and node.value in (0.47, 570, 319.5, 239.5) and path.parent.name != "synthetic":
                # (the scene generator's colours and sizes may happen to equal them)
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value}")
    assert not found, found


def test_lazy_names_resolve_on_first_use_only():
    code = ("import sys, zisvfm_lite; assert 'zisvfm_lite.models.sam' not in sys.modules; "
            "f = zisvfm_lite.checkpoints_available; from zisvfm_lite.models import checkpoints; "
            "assert f is checkpoints.checkpoints_available and 'torch' not in sys.modules; "
            "from zisvfm_lite import scenes; assert scenes.generate_scene is scenes.synthetic."
            "generate_scene\n"
            "try:\n    zisvfm_lite.no_such_name\nexcept AttributeError as e:\n    print(e)")
    out = _run_python(code)
    assert out.returncode == 0, out.stderr
    assert "module 'zisvfm_lite' has no attribute 'no_such_name'" in out.stdout


def test_ruff_is_configured_and_run_first_by_the_whole_suite():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["ruff"]
    assert config["line-length"] == 120 and {"E", "F", "W"} <= set(config["lint"]["select"])
    kit = (ROOT / "kit").read_text()
    test_block = kit[kit.index("    test)"):kit.index(";;", kit.index("    test)"))]
    assert test_block.index("ruff check zisvfm_lite tests") < test_block.index("-m pytest")


# ----------------------------------------------------------------------------- the package's shape

def _package_modules() -> dict[str, Path]:
    package = ROOT / "zisvfm_lite"
    modules = {}
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def test_no_module_over_600_lines_and_no_function_over_80():
    import ast

    long_modules, long_functions = [], []
    for path in _package_modules().values():
        text = path.read_text()
        if text.count("\n") > 600:
            long_modules.append(f"{path.relative_to(ROOT)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 80:
                long_functions.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert not long_modules and not long_functions, (long_modules, long_functions)


def test_the_package_has_no_import_cycle_counting_imports_inside_functions(tmp_path):
    """An import inside a function closes a circle as surely as one at the top (issue 26)."""
    planted = tmp_path / "pkg"
    planted.mkdir()
    (planted / "__init__.py").write_text("")
    (planted / "a.py").write_text("from .b import g\n")
    (planted / "b.py").write_text("def g():\n    from . import a\n    return a\n")
    assert figures(planted)["import circles"] == [["pkg.a", "pkg.b"]]   # the planted circle is seen
    assert figures(ROOT / "zisvfm_lite")["import circles"] == []
    sweep = (ROOT / "zisvfm_lite" / "reproduce" / "sweep.py").read_text()
    assert not re.search(r"from \.runner import|import runner", sweep)  # issue 18's cycle, not even in a function


def test_the_package_does_not_reach_into_the_checkout():
    """Folders outside the package are found in constants.py only (no ``__file__`` path arithmetic elsewhere),
    and nothing in the package reads the checkout's tests folder."""
    offenders, home = [], ROOT / "zisvfm_lite" / "constants.py"
    for path in _package_modules().values():
        for i, line in enumerate(path.read_text().splitlines()):
            code = line.split("#")[0]
            if path != home and ("__file__" in code or re.search(r"\.parents\[\d", code)):
                offenders.append(f"{path.relative_to(ROOT)}:{i + 1}: {line.strip()}")
            if re.search(r"[\"'/]tests[\"'/]|load_test_module|^\s*(from|import) tests\b", code):
                offenders.append(f"{path.relative_to(ROOT)}:{i + 1}: names the tests folder: {line.strip()}")
    assert not offenders, offenders


def test_public_functions_document_parameters_and_returns_in_numpydoc():
    problems = [p for f in sorted((ROOT / "zisvfm_lite").rglob("*.py")) for p in docstyle.problems(f)]
    assert not problems, f"{len(problems)} docstring problem(s), e.g. {problems[:5]}"


def test_the_docstring_checker_finds_what_is_missing(tmp_path):
    source = tmp_path / "example.py"
    source.write_text('''
def documented(a, b=1):
    """Sum.

    Parameters
    ----------
    a, b : int
        The terms.

    Returns
    -------
    int
        The sum.
    """
    return a + b


def lacks_b_and_returns(a, b):
    """Sum.

    Parameters
    ----------
    a : int
        A term.
    """
    return a + b


class Thing:
    def method(self, x):
        return None

    @property
    def size(self):
        return 3


def _private(z):
    return z
''')
    found = [line.split(" ", 1)[1] for line in docstyle.problems(source)]
    assert found == ["lacks_b_and_returns: Parameters lacks b", "lacks_b_and_returns: no Returns section",
                     "Thing.method: no docstring"]
