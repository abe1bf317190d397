"""The MediaPipe model registry: official URLs and SHA-256, download cache, local overrides.

Where a model comes from, first match wins:

1. the environment variable (``GESTURE_SUPERVISOR_HAND_MODEL`` / ``GESTURE_SUPERVISOR_POSE_MODEL``):
   a local file used as given;
2. the config key (``perception.models.hand_model_path`` / ``pose_model_path``): likewise;
3. the download cache (``perception.models.cache_dir``, default
   ``$XDG_CACHE_HOME/gesture-supervisor/models``), filled by ``gesture-supervisor models fetch``.

A local file (1, 2) is checked against ``*_sha256`` only when one is configured. A cached file is
always checked against the registry. The official *pose full* bundle has no SHA-256 recorded in
this project: on its first download the hash is computed, written next to it as
``<file>.sha256`` and every later load is verified against that (trust on first download).
Downloads go to a temporary file in the cache directory, are verified, then renamed into place,
so an interrupted or wrong download never leaves a file that would be loaded.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
import urllib.error
import urllib.request
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Protocol

from supervisor.config.perception import ModelsConfig, PoseVariant
from supervisor.errors import ModelError

_log = logging.getLogger(__name__)

HAND_MODEL_ENV = "GESTURE_SUPERVISOR_HAND_MODEL"
POSE_MODEL_ENV = "GESTURE_SUPERVISOR_POSE_MODEL"
_CHUNK = 1 << 20


class ModelKind(StrEnum):
    """The two landmarkers the pipeline runs."""

    HAND = "hand"
    POSE = "pose"


@dataclass(frozen=True, slots=True)
class ModelSpec:
    """One official model bundle."""

    name: str  # registry key, e.g. "pose_lite"
    kind: ModelKind
    filename: str  # file name in the cache
    url: str
    sha256: str | None  # None: not recorded, trust on first download


REGISTRY: Mapping[str, ModelSpec] = {
    spec.name: spec
    for spec in (
        ModelSpec(
            "hand", ModelKind.HAND, "hand_landmarker.task",
            "https://storage.googleapis.com/mediapipe-models/hand_landmarker/hand_landmarker/"
            "float16/1/hand_landmarker.task",
            "fbc2a30080c3c557093b5ddfc334698132eb341044ccee322ccf8bcf3607cde1",
        ),
        ModelSpec(
            "pose_lite", ModelKind.POSE, "pose_landmarker_lite.task",
            "https://storage.googleapis.com/mediapipe-models/pose_landmarker/pose_landmarker_lite/"
            "float16/1/pose_landmarker_lite.task",
            "59929e1d1ee95287735ddd833b19cf4ac46d29bc7afddbbf6753c459690d574a",
        ),
        ModelSpec(
            "pose_full", ModelKind.POSE, "pose_landmarker_full.task",
            "https://storage.googleapis.com/mediapipe-models/pose_landmarker/pose_landmarker_full/"
            "float16/1/pose_landmarker_full.task",
            None,
        ),
    )
}


class ModelOrigin(StrEnum):
    """Where :func:`resolve_model` found the file."""

    ENV = "env"
    CONFIG = "config"
    CACHE = "cache"


@dataclass(frozen=True, slots=True)
class ResolvedModel:
    """A model file ready to load, and why it was chosen."""

    kind: ModelKind
    path: Path
    origin: ModelOrigin
    expected_sha256: str | None  # what it was verified against (None: local file, no hash set)


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/gesture-supervisor/models`` (``~/.cache/...`` when unset)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "gesture-supervisor" / "models"


def cache_dir(cfg: ModelsConfig, override: str | Path | None = None) -> Path:
    """The download cache in force: ``override`` > config > default."""
    if override is not None:
        return Path(override).expanduser()
    return Path(cfg.cache_dir).expanduser() if cfg.cache_dir else default_cache_dir()


def registry_spec(kind: ModelKind, cfg: ModelsConfig) -> ModelSpec:
    """The official bundle used for ``kind`` under this config."""
    if kind is ModelKind.HAND:
        return REGISTRY["hand"]
    return REGISTRY["pose_full" if cfg.pose_variant is PoseVariant.FULL else "pose_lite"]


def sha256_of(path: Path) -> str:
    """SHA-256 of a file, hex.

    Raises:
        ModelError: the file cannot be read.
    """
    digest = hashlib.sha256()
    try:
        with path.open("rb") as handle:
            while chunk := handle.read(_CHUNK):
                digest.update(chunk)
    except OSError as exc:
        raise ModelError(f"model file {path}: cannot be read ({exc.strerror or exc})") from exc
    return digest.hexdigest()


def _fetch_hint(kind: ModelKind) -> str:
    env = HAND_MODEL_ENV if kind is ModelKind.HAND else POSE_MODEL_ENV
    return (
        f"run `gesture-supervisor models fetch` to download it, or set {env} "
        f"(or perception.models.{kind.value}_model_path) to a local .task file"
    )


def verify(path: Path, expected: str | None, what: str) -> None:
    """Check that ``path`` exists and, when ``expected`` is given, has that SHA-256.

    Raises:
        ModelError: missing, unreadable or wrong hash; the message names the file.
    """
    if not path.is_file():
        raise ModelError(f"{what} {path}: not found")
    if expected is not None:
        actual = sha256_of(path)
        if actual.lower() != expected.lower():
            raise ModelError(
                f"{what} {path}: SHA-256 mismatch (expected {expected.lower()}, got {actual}); "
                "the file is corrupt or not the configured model"
            )


def _recorded_hash_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def expected_cache_hash(spec: ModelSpec, path: Path) -> str | None:
    """The hash a cached file must have: the registry's, or the one recorded on first download."""
    if spec.sha256 is not None:
        return spec.sha256
    recorded = _recorded_hash_path(path)
    if recorded.is_file():
        return recorded.read_text(encoding="utf-8").split()[0]
    return None


def local_model(
    kind: ModelKind, cfg: ModelsConfig, environ: Mapping[str, str] | None = None
) -> tuple[Path, ModelOrigin, str] | None:
    """The local file that overrides the cache for ``kind`` (environment first, then config), with
    its origin and a description (``from GESTURE_SUPERVISOR_HAND_MODEL``); None: the cache is used."""
    env = os.environ if environ is None else environ
    env_name = HAND_MODEL_ENV if kind is ModelKind.HAND else POSE_MODEL_ENV
    configured_path = cfg.hand_model_path if kind is ModelKind.HAND else cfg.pose_model_path
    if env.get(env_name):
        return Path(env[env_name]).expanduser(), ModelOrigin.ENV, f"from {env_name}"
    if configured_path:
        key = f"perception.models.{kind.value}_model_path"
        return Path(configured_path).expanduser(), ModelOrigin.CONFIG, key
    return None


def resolve_model(
    kind: ModelKind,
    cfg: ModelsConfig,
    *,
    environ: Mapping[str, str] | None = None,
) -> ResolvedModel:
    """Find and verify the model file for ``kind`` (setup-path: hashes the file).

    Raises:
        ModelError: no file at the chosen place (with how to get one), or a hash mismatch.
    """
    configured_hash = cfg.hand_model_sha256 if kind is ModelKind.HAND else cfg.pose_model_sha256
    what = f"{kind.value} model"
    local = local_model(kind, cfg, environ)
    if local is not None:
        path, origin, described = local
        where = f"{what} ({described})"
    else:
        spec = registry_spec(kind, cfg)
        path = cache_dir(cfg) / spec.filename
        if not path.is_file():
            raise ModelError(f"{what} not found in the model cache ({path}): {_fetch_hint(kind)}")
        expected = expected_cache_hash(spec, path)
        verify(path, expected, f"cached {what}")
        return ResolvedModel(kind, path, ModelOrigin.CACHE, expected)
    if not path.is_file():
        raise ModelError(f"{where} {path}: not found; {_fetch_hint(kind)}")
    verify(path, configured_hash, where)
    return ResolvedModel(kind, path, origin, configured_hash)


class _Response(Protocol):
    def read(self, size: int = -1, /) -> bytes: ...
    def __enter__(self) -> _Response: ...
    def __exit__(self, *exc: object) -> object: ...


Opener = Callable[[str, float], _Response]


def _default_opener(url: str, timeout: float) -> _Response:
    response: _Response = urllib.request.urlopen(url, timeout=timeout)
    return response


def fetch_model(
    spec: ModelSpec,
    directory: Path,
    *,
    timeout_s: float = 30.0,
    opener: Opener = _default_opener,
    url: str | None = None,
) -> Path:
    """Download ``spec`` into ``directory`` unless a verified copy is there; return its path.

    One attempt, no retries. The download lands in a temporary file next to the target, is
    verified, and only then renamed into place (atomic on one file system).

    Raises:
        ModelError: the server cannot be reached or answers with an error, the download is
            incomplete, the SHA-256 does not match, or the directory is not writable.
    """
    target = directory / spec.filename
    if target.is_file():
        expected = expected_cache_hash(spec, target)
        if expected is not None and sha256_of(target) == expected:
            return target
        _log.warning("cached %s does not verify; downloading it again", target)
    source = url or spec.url
    try:
        directory.mkdir(parents=True, exist_ok=True)
        handle, tmp_name = tempfile.mkstemp(prefix=f".{spec.filename}.", suffix=".part", dir=directory)
    except OSError as exc:
        raise ModelError(f"model cache {directory}: not writable ({exc.strerror or exc})") from exc
    tmp = Path(tmp_name)
    try:
        digest = hashlib.sha256()
        with os.fdopen(handle, "wb") as out, opener(source, timeout_s) as response:
            while chunk := response.read(_CHUNK):
                digest.update(chunk)
                out.write(chunk)
        actual = digest.hexdigest()
        if spec.sha256 is not None and actual != spec.sha256:
            raise ModelError(
                f"download of {spec.name} from {source}: SHA-256 mismatch "
                f"(expected {spec.sha256}, got {actual}); nothing was installed"
            )
        os.replace(tmp, target)
        if spec.sha256 is None:
            _recorded_hash_path(target).write_text(f"{actual}  {spec.filename}\n", encoding="utf-8")
            _log.warning(
                "%s has no SHA-256 in the registry; recorded %s on first download (%s)",
                spec.name, actual, _recorded_hash_path(target),
            )
        return target
    except (urllib.error.URLError, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", None) or getattr(exc, "strerror", None) or exc
        env = HAND_MODEL_ENV if spec.kind is ModelKind.HAND else POSE_MODEL_ENV
        raise ModelError(
            f"download of {spec.name} from {source} failed: {reason}. Without network access, "
            f"copy the file to {target} or point {env} at a local copy"
        ) from exc
    finally:
        if tmp.exists():
            tmp.unlink()
