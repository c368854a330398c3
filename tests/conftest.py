"""What the test modules share: pytest fixtures (the helpers they import live in :mod:`tests.support`).

``tests`` is a package, so pytest puts the checkout's root on ``sys.path`` and every test imports
``tests.support.x`` / ``tests.benchmarks.x`` without path edits.
"""
import pytest


@pytest.fixture()
def isolated_checkpoint_cache(tmp_path, monkeypatch):
    """No test reads the user's real cache or $ZISVFM_CHECKPOINTS, and no proxy is used."""
    from zisvfm_lite.models import checkpoints as ck

    monkeypatch.delenv(ck.ENV_VAR, raising=False)
    monkeypatch.setattr(ck, "default_cache_dir", lambda: tmp_path / "hub_checkpoints")
    for name in ("http_proxy", "HTTP_PROXY", "https_proxy", "HTTPS_PROXY", "all_proxy", "ALL_PROXY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("no_proxy", "127.0.0.1,localhost")


#: Test modules that run for minutes (the second nbval pass, with baseline SIMD kernels). ``./kit test``
#: hands modules to its two workers in collection order (``--dist loadscope --no-loadscope-reorder``), so
#: these go first: one worker runs them while the other works through the rest, instead of the run
#: ending on them alone.
SLOWEST_FIRST = ("tests/test_portable_outputs.py",)


def pytest_collection_modifyitems(items):
    """Move the modules of :data:`SLOWEST_FIRST` to the front (a stable sort keeps the rest in order)."""
    items.sort(key=lambda item: not item.nodeid.startswith(SLOWEST_FIRST))
