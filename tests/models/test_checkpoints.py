"""Checkpoint registry, look-up, download and loading; no external host is ever contacted.

Downloads are served by a loopback ``http.server`` on 127.0.0.1 that the test starts and stops.
"""
from __future__ import annotations

import hashlib
import http.server
import io
import logging
import re
import threading

import numpy as np
import pytest
import torch

from tests.support.tiny_models import blob_image, dinov2_official_state_dict, tiny_dinov2, tiny_sam_official

from zisvfm_lite.models import checkpoints as ck
from zisvfm_lite.models.fetch import download_checkpoint, fetch_main, fetch_models
from zisvfm_lite.models.checkpoints import (CheckpointDownloadError, CheckpointSpec, checkpoints_available,
                                            load_state_dict_file,
                                            resolve_checkpoint)
from zisvfm_lite.models.dinov2 import DinoV2Descriptor, load_dinov2, load_dinov2_state_dict
from zisvfm_lite.models.sam import load_sam, load_sam_state_dict


pytestmark = pytest.mark.usefixtures("isolated_checkpoint_cache")  # tests/conftest.py: no real cache, no proxy


# ----------------------------------------------------------------------------- registry

def test_sam_registry_is_the_official_files():
    assert {k: v.filename for k, v in ck.SAM_CHECKPOINTS.items()} == {
        "vit_h": "sam_vit_h_4b8939.pth", "vit_l": "sam_vit_l_0b3195.pth", "vit_b": "sam_vit_b_01ec64.pth"}
    for spec in ck.SAM_CHECKPOINTS.values():
        assert spec.url == "https://dl.fbaipublicfiles.com/segment_anything/" + spec.filename
        assert re.fullmatch(r"[0-9a-f]{64}", spec.sha256)


def test_dinov2_registry_matches_timms_own_pretrained_configs():
    import timm
    from timm.models import get_pretrained_cfg

    assert ck.DINOV2_VARIANTS["vitb14_reg"] == "vit_base_patch14_reg4_dinov2"
    for variant, arch in ck.DINOV2_VARIANTS.items():
        assert timm.is_model(arch)
        assert ck.DINOV2_CHECKPOINTS[variant].url == get_pretrained_cfg(f"{arch}.lvd142m").url


# ----------------------------------------------------------------------------- look-up

def test_resolution_order_and_missing_file_message(tmp_path, monkeypatch):
    name = "sam_vit_h_4b8939.pth"
    with pytest.raises(FileNotFoundError) as info:
        resolve_checkpoint("sam", "vit_h")
    assert name in str(info.value) and "python -m zisvfm_lite fetch-models --sam vit_h" in str(info.value)
    assert not checkpoints_available("vit_h", "vitb14_reg")

    cache = tmp_path / "hub_checkpoints"
    cache.mkdir()
    (cache / name).write_bytes(b"x")
    assert resolve_checkpoint("sam", "vit_h") == cache / name
    env = tmp_path / "env"
    env.mkdir()
    (env / name).write_bytes(b"y")
    monkeypatch.setenv(ck.ENV_VAR, str(env))
    assert resolve_checkpoint("sam", "vit_h") == env / name  # the env folder overrides the cache
    local = tmp_path / "my_sam.pth"
    local.write_bytes(b"z")
    assert resolve_checkpoint("sam", "vit_h", path=local) == local  # an explicit file overrides both
    assert resolve_checkpoint("sam", "vit_h", path=env) == env / name  # a folder holding the official name
    with pytest.raises(FileNotFoundError, match="nothing.pth"):
        resolve_checkpoint("sam", "vit_h", path=tmp_path / "nothing.pth")

    assert not checkpoints_available("vit_h", "vitb14_reg")
    assert checkpoints_available("vit_h", "vitb14_reg", vit_checkpoint=local)  # explicit file counts
    assert not checkpoints_available("vit_h", "vitb14_reg", sam_checkpoint=tmp_path / "nothing.pth",
                                     vit_checkpoint=local)
    (env / "dinov2_vitb14_reg4_pretrain.pth").write_bytes(b"w")
    assert checkpoints_available("vit_h", "vitb14_reg")
    with pytest.raises(ValueError, match="sam_model"):
        resolve_checkpoint("sam", "vit_x")
    with pytest.raises(FileNotFoundError, match="--vit vitl14 --cache-dir"):
        resolve_checkpoint("vit", "vitl14", cache_dir=tmp_path / "elsewhere")


def test_cpu_is_logged_once(caplog, monkeypatch):
    monkeypatch.setattr(ck, "_CPU_NOTICE_GIVEN", False)
    with caplog.at_level(logging.WARNING, logger=ck.logger.name):
        assert ck.resolve_device("cpu").type == "cpu"
        ck.resolve_device("cpu")
    assert sum("CPU" in r.getMessage() and "slow" in r.getMessage() for r in caplog.records) == 1
    with pytest.raises(ValueError, match="device"):
        ck.resolve_device("tpu-9")


# ----------------------------------------------------------------------------- loading

def _assert_same_state(a: dict, b: dict, atol=0.0):
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=atol, msg=key)


def test_sam_round_trip_in_the_official_layout(tmp_path):
    source = tiny_sam_official(seed=0)
    path = tmp_path / "tiny_sam.pth"
    torch.save(source.state_dict(), path)
    target = tiny_sam_official(seed=1)
    assert not torch.equal(target.mask_decoder.iou_token.weight, source.mask_decoder.iou_token.weight)
    load_sam_state_dict(target, load_state_dict_file(path, "SAM tiny"), path.name)
    _assert_same_state(target.state_dict(), source.state_dict())


def test_sam_wrong_type_and_damaged_files(tmp_path):
    source = tiny_sam_official(embed_dim=16)
    path = tmp_path / "tiny_sam.pth"
    torch.save(source.state_dict(), path)
    state = load_state_dict_file(path, "SAM tiny")
    with pytest.raises(ValueError) as info:
        load_sam_state_dict(tiny_sam_official(embed_dim=32), state, path.name, "custom-32")
    message = str(info.value)
    assert "tiny_sam.pth" in message and "custom-32" in message and "\n" not in message and len(message) < 300
    with pytest.raises(ValueError, match="vit_b"):  # refused before a ViT-B is even built
        load_sam("vit_b", checkpoint=path)
    incomplete = dict(state)
    incomplete.pop("mask_decoder.iou_token.weight")
    with pytest.raises(ValueError, match="1 missing"):
        load_sam_state_dict(tiny_sam_official(), incomplete, "incomplete.pth")

    data = path.read_bytes()
    truncated = tmp_path / "sam_vit_h_4b8939.pth"
    for size in (len(data) // 2, 5000):  # cut in half, and cut very short (torch raises OSError then)
        truncated.write_bytes(data[:size])
        with pytest.raises(ValueError) as info:
            load_sam("vit_h", checkpoint=truncated)
        message = str(info.value)
        assert "sam_vit_h_4b8939.pth" in message and "SAM vit_h" in message and "truncated" in message
        assert "fetch-models --sam vit_h" in message
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint at all")
    with pytest.raises(ValueError, match="junk.pth"):
        load_state_dict_file(tmp_path / "junk.pth", "SAM vit_b")


@pytest.mark.parametrize("registers", [4, 0])
def test_dinov2_round_trip_from_the_official_layout(tmp_path, registers):
    source = tiny_dinov2(reg_tokens=registers, seed=0)
    official = dinov2_official_state_dict(source)
    assert "mask_token" in official and (("register_tokens" in official) == (registers > 0))
    if registers:
        assert official["pos_embed"].shape[1] == source.pos_embed.shape[1] + 1  # CLS position inside
    path = tmp_path / "tiny_dinov2.pth"
    torch.save(official, path)
    target = tiny_dinov2(reg_tokens=registers, seed=7)
    load_dinov2_state_dict(target, load_state_dict_file(path, "DINOv2 tiny"), path.name)
    _assert_same_state(target.state_dict(), source.state_dict(), atol=1e-6)
    rgb = blob_image(42, 70)
    a, b = DinoV2Descriptor(source).describe(rgb), DinoV2Descriptor(target).describe(rgb)
    np.testing.assert_allclose(a.attention, b.attention, rtol=1e-5)
    np.testing.assert_allclose(a.keys, b.keys, rtol=1e-5, atol=1e-6)


def test_dinov2_wrong_variant_and_damaged_files(tmp_path):
    path = tmp_path / "dinov2_vitb14_reg4_pretrain.pth"
    torch.save(dinov2_official_state_dict(tiny_dinov2(reg_tokens=4)), path)
    state = load_state_dict_file(path, "DINOv2 tiny")
    with pytest.raises(ValueError, match="with registers.*not the expected"):
        load_dinov2_state_dict(tiny_dinov2(reg_tokens=0), dict(state), path.name)
    with pytest.raises(ValueError, match="width 32"):
        load_dinov2_state_dict(tiny_dinov2(embed_dim=48), dict(state), path.name)
    with pytest.raises(ValueError, match="vitb14_reg"):  # refused before a ViT-B is built
        load_dinov2("vitb14_reg", checkpoint=path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 100])
    with pytest.raises(ValueError, match="dinov2_vitb14_reg4_pretrain.pth.*DINOv2 vitb14_reg"):
        load_dinov2("vitb14_reg", checkpoint=path)


# ----------------------------------------------------------------------------- download (loopback only)

class _Server:
    """A loopback HTTP server in a thread serving ``routes``: path -> (body, bytes actually sent)."""

    def __init__(self, routes: dict[str, tuple[bytes, int]]):
        self.routes, self.hits = routes, []
        outer = self

        class Handler(http.server.BaseHTTPRequestHandler):
            timeout = 5

            def do_GET(self):  # noqa: N802 - http.server's naming
                outer.hits.append(self.path)
                if self.path not in outer.routes:
                    self.send_error(404)
                    return
                body, sent = outer.routes[self.path]
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body[:sent])  # sent < len(body): the connection closes early
                self.close_connection = True

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self.stopper = threading.Timer(60, self.httpd.shutdown)  # stops by itself even if a test hangs

    def __enter__(self):
        self.thread.start()
        self.stopper.start()
        return self

    def __exit__(self, *exc):
        self.stopper.cancel()
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)


@pytest.fixture(scope="module")
def payload():
    buffer = io.BytesIO()
    torch.save({"weight": torch.arange(20000, dtype=torch.float32)}, buffer)
    return buffer.getvalue()


def _spec(url, sha256=None, family="sam", model_type="vit_b", filename="sam_vit_b_01ec64.pth"):
    return CheckpointSpec(family, model_type, filename, url, sha256=sha256)


def test_download_good_file(tmp_path, payload):
    digest = hashlib.sha256(payload).hexdigest()
    with _Server({"/good.pth": (payload, len(payload))}) as server:
        path = download_checkpoint(_spec(server.url + "/good.pth", digest), tmp_path / "cache", progress=False)
        again = download_checkpoint(_spec(server.url + "/good.pth", digest), tmp_path / "cache", progress=False)
    assert path == again == tmp_path / "cache" / "sam_vit_b_01ec64.pth" and path.read_bytes() == payload
    assert server.hits == ["/good.pth"]  # the second call found the file and did not download
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == ["sam_vit_b_01ec64.pth"]


@pytest.mark.parametrize("with_hash", [True, False])
def test_interrupted_download_leaves_no_file(tmp_path, payload, with_hash):
    digest = hashlib.sha256(payload).hexdigest() if with_hash else None
    with _Server({"/cut.pth": (payload, len(payload) // 2)}) as server:
        with pytest.raises(CheckpointDownloadError, match="sam_vit_b_01ec64.pth"):
            download_checkpoint(_spec(server.url + "/cut.pth", digest), tmp_path / "cache", progress=False)
    assert list((tmp_path / "cache").iterdir()) == []


def test_corrupted_download_leaves_no_file(tmp_path, payload):
    corrupted = bytearray(payload)
    corrupted[len(corrupted) // 2] ^= 0xFF
    digest = hashlib.sha256(payload).hexdigest()
    with _Server({"/bad.pth": (bytes(corrupted), len(corrupted))}) as server:
        with pytest.raises(CheckpointDownloadError, match="invalid hash"):
            download_checkpoint(_spec(server.url + "/bad.pth", digest), tmp_path / "cache", progress=False)
        # without a published digest the archive's CRC check catches the same damage
        with pytest.raises(CheckpointDownloadError, match="CRC"):
            download_checkpoint(_spec(server.url + "/bad.pth", None), tmp_path / "cache", progress=False)
    assert list((tmp_path / "cache").iterdir()) == []


def test_fetch_models_and_command_line(tmp_path, payload, monkeypatch, capsys):
    with _Server({"/sam.pth": (payload, len(payload)), "/dino.pth": (payload, len(payload))}) as server:
        monkeypatch.setitem(ck.SAM_CHECKPOINTS, "vit_b", _spec(server.url + "/sam.pth",
                                                              hashlib.sha256(payload).hexdigest()))
        monkeypatch.setitem(ck.DINOV2_CHECKPOINTS, "vits14", _spec(server.url + "/dino.pth", family="vit",
                                                                   model_type="vits14",
                                                                   filename="dinov2_vits14_pretrain.pth"))
        cache = tmp_path / "cache"
        assert fetch_main(["--sam", "vit_b", "--cache-dir", str(cache), "--no-progress"]) == 0
        assert server.hits == ["/sam.pth"]  # only the one asked for
        paths = fetch_models(sam="vit_b", vit="vits14", cache_dir=cache, progress=False, print_fn=print)
        assert server.hits == ["/sam.pth", "/dino.pth"] and paths["sam"].read_bytes() == payload
        assert "already present" in capsys.readouterr().out
        assert resolve_checkpoint("vit", "vits14", cache_dir=cache) == paths["vit"]
        monkeypatch.setenv(ck.ENV_VAR, str(tmp_path / "env_folder"))
        fetch_models(sam="vit_b", vit=None, progress=False, print_fn=lambda *a: None)
        assert (tmp_path / "env_folder" / "sam_vit_b_01ec64.pth").is_file()  # downloads go to the env folder
        monkeypatch.setitem(ck.SAM_CHECKPOINTS, "vit_l", _spec(server.url + "/missing.pth", model_type="vit_l",
                                                              filename="sam_vit_l_0b3195.pth"))
        assert fetch_main(["--sam", "vit_l", "--cache-dir", str(cache), "--no-progress"]) == 1
    assert "sam_vit_l_0b3195.pth" in capsys.readouterr().err
    assert fetch_main(["--list", "--cache-dir", str(cache)]) == 0
    listing = capsys.readouterr().out
    assert "sam_vit_h_4b8939.pth" in listing and "present" in listing


# ----------------------------------------------------------------------------- backends

def test_foundation_backends_from_given_models_and_missing_weights(tmp_path):
    from tests.support.tiny_models import tiny_sam

    from zisvfm_lite.models import build_foundation_backends
    from zisvfm_lite.models.interfaces import Backends

    sam, dino = tiny_sam(), tiny_dinov2()
    backends = build_foundation_backends(sam=sam, vit=dino, device="cpu", amg_settings={"points_per_side": 2},
                                         segmenter_options={"batch_size": 8})
    assert isinstance(backends, Backends) and not backends.is_standin
    assert backends.proposals.sam is sam and backends.segmenter.sam is sam  # one SAM for stages 1 and 3
    assert backends.descriptor.model is dino and backends.segmenter.batch_size == 8
    assert backends.proposals.generator.box_nms_thresh == 0.5
    assert any("points_per_side" in note for note in backends.notes)
    assert "SAM" in backends.label() and "DINOv2" in backends.label()
    with pytest.raises(FileNotFoundError, match=r"sam_vit_h_4b8939\.pth.*fetch-models --sam vit_h"):
        build_foundation_backends(device="cpu")
    with pytest.raises(FileNotFoundError, match=r"dinov2_vitb14_reg4_pretrain\.pth.*--vit vitb14_reg"):
        build_foundation_backends(sam=sam, device="cpu")
    with pytest.raises(ValueError, match="sam"):
        build_foundation_backends(sam="vit_h", vit=dino, device="cpu")


def test_present_but_damaged_files_are_fetched_again(tmp_path, payload, capsys):
    """A zero-byte, truncated or (with --verify) corrupted file already in the cache is not
    "already present": it is named, downloaded again, and the good file replaces it."""
    digest = hashlib.sha256(payload).hexdigest()
    cache = tmp_path / "cache"
    cache.mkdir()
    target = cache / "sam_vit_b_01ec64.pth"
    with _Server({"/sam.pth": (payload, len(payload))}) as server:
        spec = CheckpointSpec("sam", "vit_b", "sam_vit_b_01ec64.pth", server.url + "/sam.pth", sha256=digest,
                              size=len(payload))
        ck.SAM_CHECKPOINTS["vit_b"], original = spec, ck.SAM_CHECKPOINTS["vit_b"]
        try:
            for damaged in (b"", payload[: len(payload) // 2]):
                target.write_bytes(damaged)
                assert fetch_main(["--sam", "vit_b", "--cache-dir", str(cache), "--no-progress"]) == 0
                out = capsys.readouterr().out
                assert f"the file at {target} is" in out and "downloading it again" in out
                assert target.read_bytes() == payload
            flipped = bytearray(payload)
            flipped[100] ^= 0xFF
            target.write_bytes(bytes(flipped))  # same size: only the full hash finds it
            assert fetch_main(["--sam", "vit_b", "--cache-dir", str(cache), "--no-progress"]) == 0
            assert "already present" in capsys.readouterr().out and target.read_bytes() != payload
            assert fetch_main(["--list", "--verify", "--cache-dir", str(cache)]) == 1
            assert "DAMAGED" in capsys.readouterr().out
            assert fetch_main(["--sam", "vit_b", "--cache-dir", str(cache), "--no-progress", "--verify"]) == 0
            assert "has SHA-256" in capsys.readouterr().out and target.read_bytes() == payload
            assert fetch_main(["--sam", "vit_b", "--cache-dir", str(cache), "--no-progress", "--verify"]) == 0
            out = capsys.readouterr().out
            assert "already present" in out and "(verified)" in out
        finally:
            ck.SAM_CHECKPOINTS["vit_b"] = original
    assert server.hits == ["/sam.pth"] * 3


def test_registry_sizes_are_the_official_files():
    assert {k: v.size for k, v in ck.SAM_CHECKPOINTS.items()} == {
        "vit_h": 2564550879, "vit_l": 1249524607, "vit_b": 375042383}
