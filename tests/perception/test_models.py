"""Model registry: local overrides, hash checks, the cache, and downloads (over a real local HTTP server).

No test reaches the internet: "offline" is an unreachable local port, and the downloads come
from an ``http.server`` on 127.0.0.1 serving real bytes.
"""

from __future__ import annotations

import hashlib
import shutil
import socket
from pathlib import Path

import pytest

from supervisor.config.perception import ModelsConfig, PoseVariant
from supervisor.errors import ModelError
from supervisor.perception.models import (
    HAND_MODEL_ENV,
    POSE_MODEL_ENV,
    REGISTRY,
    ModelKind,
    ModelOrigin,
    ModelSpec,
    expected_cache_hash,
    fetch_model,
    resolve_model,
    verify,
)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_registry_pins_the_official_urls_and_hashes() -> None:
    assert REGISTRY["hand"].sha256 == "fbc2a30080c3c557093b5ddfc334698132eb341044ccee322ccf8bcf3607cde1"
    assert REGISTRY["pose_lite"].sha256 == "59929e1d1ee95287735ddd833b19cf4ac46d29bc7afddbbf6753c459690d574a"
    assert REGISTRY["pose_full"].sha256 is None  # not recorded: trust on first download
    google = "https://storage.googleapis.com/mediapipe-models/"
    assert all(s.url.startswith(google) for s in REGISTRY.values())


def test_env_override_is_used_as_given_without_a_hash(tmp_path: Path) -> None:
    model = tmp_path / "my_hand.task"
    model.write_bytes(b"any bytes: not checked without a configured hash")
    cfg = ModelsConfig(hand_model_path=str(tmp_path / "ignored.task"))
    resolved = resolve_model(ModelKind.HAND, cfg, environ={HAND_MODEL_ENV: str(model)})
    assert (resolved.path, resolved.origin, resolved.expected_sha256) == (model, ModelOrigin.ENV, None)


def test_configured_hash_is_checked_on_a_local_file(tmp_path: Path) -> None:
    model = tmp_path / "pose.task"
    model.write_bytes(b"pose bytes")
    good = ModelsConfig(pose_model_path=str(model), pose_model_sha256=_sha(b"pose bytes"))
    assert resolve_model(ModelKind.POSE, good, environ={}).origin is ModelOrigin.CONFIG
    bad = ModelsConfig(pose_model_path=str(model), pose_model_sha256=_sha(b"other bytes"))
    with pytest.raises(ModelError, match=r"pose\.task: SHA-256 mismatch"):
        resolve_model(ModelKind.POSE, bad, environ={})
    # The env override also honours the configured hash.
    with pytest.raises(ModelError, match="SHA-256 mismatch"):
        resolve_model(ModelKind.POSE, bad, environ={POSE_MODEL_ENV: str(model)})


def test_missing_model_says_how_to_get_it(tmp_path: Path) -> None:
    cfg = ModelsConfig(cache_dir=str(tmp_path))
    with pytest.raises(ModelError) as info:
        resolve_model(ModelKind.HAND, cfg, environ={})
    message = str(info.value)
    assert "gesture-supervisor models fetch" in message and HAND_MODEL_ENV in message
    with pytest.raises(ModelError, match=rf"{POSE_MODEL_ENV}.*nothere\.task: not found"):
        resolve_model(ModelKind.POSE, cfg, environ={POSE_MODEL_ENV: str(tmp_path / "nothere.task")})


def test_cached_official_file_is_verified_against_the_registry(tmp_path: Path, hand_model_path: Path) -> None:
    cfg = ModelsConfig(cache_dir=str(tmp_path))
    shutil.copy(hand_model_path, tmp_path / "hand_landmarker.task")
    resolved = resolve_model(ModelKind.HAND, cfg, environ={})
    assert resolved.origin is ModelOrigin.CACHE and resolved.expected_sha256 == REGISTRY["hand"].sha256
    with (tmp_path / "hand_landmarker.task").open("r+b") as handle:  # one flipped byte
        handle.seek(1000)
        byte = handle.read(1)
        handle.seek(1000)
        handle.write(bytes([byte[0] ^ 0xFF]))
    with pytest.raises(ModelError, match=r"cached hand model .* SHA-256 mismatch"):
        resolve_model(ModelKind.HAND, cfg, environ={})


def test_pose_variant_selects_the_cached_bundle(tmp_path: Path) -> None:
    cfg = ModelsConfig(cache_dir=str(tmp_path), pose_variant=PoseVariant.FULL)
    with pytest.raises(ModelError, match=r"pose_landmarker_full\.task"):
        resolve_model(ModelKind.POSE, cfg, environ={})


def _spec(name: str, sha: str | None) -> ModelSpec:
    return ModelSpec(name, ModelKind.POSE, f"{name}.task", f"https://example.invalid/{name}.task", sha)


def test_fetch_verifies_and_installs_atomically(http_files: tuple[str, Path], tmp_path: Path) -> None:
    base, www = http_files
    payload = b"model bytes " * 1000
    (www / "m.task").write_bytes(payload)
    cache = tmp_path / "cache"
    path = fetch_model(_spec("m", _sha(payload)), cache, url=f"{base}/m.task", timeout_s=5)
    assert path == cache / "m.task" and path.read_bytes() == payload
    assert sorted(p.name for p in cache.iterdir()) == ["m.task"]  # no temporary file left
    # Already there and verified: no second download (the server no longer has it).
    (www / "m.task").unlink()
    assert fetch_model(_spec("m", _sha(payload)), cache, url=f"{base}/m.task", timeout_s=5) == path


def test_fetch_with_a_wrong_hash_installs_nothing(http_files: tuple[str, Path], tmp_path: Path) -> None:
    base, www = http_files
    (www / "m.task").write_bytes(b"tampered")
    cache = tmp_path / "cache"
    with pytest.raises(ModelError, match=r"SHA-256 mismatch .* nothing was installed"):
        fetch_model(_spec("m", _sha(b"original")), cache, url=f"{base}/m.task", timeout_s=5)
    assert list(cache.iterdir()) == []


def test_fetch_without_a_recorded_hash_trusts_the_first_download(
    http_files: tuple[str, Path], tmp_path: Path
) -> None:
    base, www = http_files
    (www / "full.task").write_bytes(b"first download")
    cache = tmp_path / "cache"
    spec = _spec("full", None)
    path = fetch_model(spec, cache, url=f"{base}/full.task", timeout_s=5)
    recorded = (cache / "full.task.sha256").read_text().split()[0]
    assert recorded == _sha(b"first download")
    path.write_bytes(b"changed later")  # a later load must notice
    with pytest.raises(ModelError, match="SHA-256 mismatch"):
        verify(path, expected_cache_hash(spec, path), "cached pose model")


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_fetch_offline_fails_once_with_a_clear_message(tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{_closed_port()}/hand_landmarker.task"
    with pytest.raises(ModelError) as info:
        fetch_model(REGISTRY["hand"], tmp_path / "cache", url=url, timeout_s=2)
    message = str(info.value)
    assert url in message and "failed" in message and HAND_MODEL_ENV in message
    assert list((tmp_path / "cache").iterdir()) == []
