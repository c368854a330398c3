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
