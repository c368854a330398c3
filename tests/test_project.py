"""The kit's set-up contract: lock file, README commands, CI entry point, CLI."""
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _lock() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "environment.lock").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, sep, version = line.partition("==")
            assert sep and version, f"environment.lock: {line!r} is not pinned with =="
            pins[re.sub(r"[-_.]+", "-", name).lower()] = version
    return pins


def test_lock_pins_every_direct_requirement():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    direct = project["dependencies"] + project["optional-dependencies"]["test"]
    pins = _lock()
    for requirement in direct:
        name = re.sub(r"[-_.]+", "-", re.split(r"[=<>\[ ;]", requirement)[0]).lower()
        assert name in pins, f"{name} is a direct requirement but not pinned in environment.lock"
    assert pins["torch"] == "2.14.1" and pins["torchvision"] == "0.29.1"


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


def test_notebook_sequence_is_numbered_and_complete():
    from zisvfm_lite.notebook_runner import notebook_sequence

    names = [p.name for p in notebook_sequence()]
    assert [n[:2] for n in names] == [f"{i:02d}" for i in range(len(names))] and len(names) == 7
