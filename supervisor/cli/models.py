"""``gesture-supervisor models list|verify|fetch``: the MediaPipe model files.

* ``list``: the registry (official URL, SHA-256) and what is in the cache.
* ``verify``: resolve the hand and pose model exactly as the daemon would (environment, config,
  cache) and check them; exit 0 when both are usable, 1 otherwise.
* ``fetch [--cache-dir DIR] [--model NAME]``: download the official bundles into the cache
  (one attempt each, SHA-256 verified, atomic rename). ``--mirror URL`` replaces
  ``https://storage.googleapis.com/`` for sites with an internal mirror.
"""

from __future__ import annotations

import argparse
import json
import sys

from supervisor.cli._help import add_command
from supervisor.cli._perception import add_config_argument, load_cli_config
from supervisor.errors import ModelError

_GOOGLE = "https://storage.googleapis.com/"


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    examples = {
        "list": ["gesture-supervisor models list", "gesture-supervisor models list --config my.yaml --json"],
        "verify": ["gesture-supervisor models verify",
                   "GESTURE_SUPERVISOR_HAND_MODEL=~/hand_landmarker.task gesture-supervisor models verify"],
        "fetch": ["gesture-supervisor models fetch",
                  "gesture-supervisor models fetch --model pose_full --mirror https://mirror.example/"],
    }  # fmt: skip
    codes = {
        "list": {0: "listed", 2: "bad config"},
        "verify": {0: "both models usable", 1: "a model is missing or its SHA-256 does not match",
                   2: "bad config"},
        "fetch": {0: "downloaded and verified", 1: "a download failed (nothing installed)",
                  2: "unknown model name or bad config"},
    }  # fmt: skip
    parser = add_command(
        sub, "models", "list, verify or download the MediaPipe model files",
        examples=[line for lines in examples.values() for line in lines[:1]],
        exit_codes={0: "ok", 1: "verify: a model is unusable; fetch: a download failed", 2: "bad input"},
    )  # fmt: skip
    actions = parser.add_subparsers(dest="models_action", metavar="ACTION", required=True)

    def action(name: str, help_text: str) -> argparse.ArgumentParser:
        return add_command(actions, name, help_text, examples=examples[name], exit_codes=codes[name])

    p_list = action("list", "show the models in force (environment, config or cache) and the registry")
    p_verify = action("verify", "check the models the daemon would load")
    p_fetch = action("fetch", "download the official models into the cache")
    for p in (p_list, p_verify, p_fetch):
        add_config_argument(p)
        p.add_argument("--cache-dir", metavar="DIR", default=None, help="model cache directory")
        p.add_argument("--json", action="store_true", help="one JSON object per line")
    p_fetch.add_argument(
        "--model", action="append", metavar="NAME", default=None,
        help="registry name to fetch (hand, pose_lite, pose_full; repeatable); default: hand and "
        "the configured pose variant",
    )
    p_fetch.add_argument("--timeout", type=float, default=30.0, help="network timeout in seconds")
    p_fetch.add_argument("--mirror", metavar="URL", default=None, help=f"replaces {_GOOGLE} in the URLs")
    parser.set_defaults(func=run)


def _emit(args: argparse.Namespace, record: dict[str, object], text: str) -> None:
    print(json.dumps(record, sort_keys=True) if args.json else text)


def run(args: argparse.Namespace) -> int:
    # Heavy-ish imports only when the command runs (the CLI module must import fast).
    from supervisor.perception import models as reg  # noqa: PLC0415

    cfg = load_cli_config(args, "models")
    if cfg is None:
        return 2
    models_cfg = cfg.perception.models
    if args.cache_dir is not None:
        models_cfg = models_cfg.model_copy(update={"cache_dir": args.cache_dir})
    directory = reg.cache_dir(models_cfg)

    if args.models_action == "list":
        for kind in reg.ModelKind:  # first what the daemon would load, so an override is not "not cached"
            in_force = reg.registry_spec(kind, models_cfg)
            local = reg.local_model(kind, models_cfg)
            path = local[0] if local else directory / in_force.filename
            origin = local[2] if local else f"cache, {in_force.name}"
            if not path.is_file():
                origin += ", missing" if local else ": not cached, run `gesture-supervisor models fetch`"
            _emit(
                args,
                {"in_force": kind.value, "path": str(path), "origin": local[1].value if local else "cache",
                 "exists": path.is_file()},
                f"{kind.value} model in force: {path} ({origin})",
            )  # fmt: skip
        for spec in reg.REGISTRY.values():
            path = directory / spec.filename
            expected = reg.expected_cache_hash(spec, path)
            state = "cached" if path.is_file() else "not cached"
            _emit(
                args,
                {"name": spec.name, "kind": spec.kind.value, "url": spec.url, "sha256": spec.sha256,
                 "path": str(path), "cached": path.is_file()},
                f"{spec.name:10} {state:10} {path}\n"
                f"{'':10} {spec.url}\n"
                f"{'':10} sha256 {expected or 'none pinned: recorded on the first download, checked after'}",
            )  # fmt: skip
        return 0

    if args.models_action == "verify":
        ok = True
        for kind in reg.ModelKind:
            try:
                resolved = reg.resolve_model(kind, models_cfg)
            except ModelError as exc:
                ok = False
                _emit(args, {"kind": kind.value, "ok": False, "error": str(exc)}, f"{kind.value}: {exc}")
                continue
            expected = resolved.expected_sha256
            checked = f"sha256 verified {expected}" if expected else "no SHA-256 configured, not checked"
            _emit(
                args,
                {"kind": kind.value, "ok": True, "path": str(resolved.path),
                 "origin": resolved.origin.value, "sha256": resolved.expected_sha256},
                f"{kind.value}: ok {resolved.path} (from {resolved.origin.value}; {checked})",
            )
        return 0 if ok else 1

    names = args.model or ["hand", reg.registry_spec(reg.ModelKind.POSE, models_cfg).name]
    unknown = [n for n in names if n not in reg.REGISTRY]
    if unknown:
        print(
            f"models fetch: unknown model {', '.join(unknown)} (expected one of: {', '.join(reg.REGISTRY)})",
            file=sys.stderr,
        )
        return 2
    failed = False
    for name in names:
        spec = reg.REGISTRY[name]
        url = spec.url if args.mirror is None else spec.url.replace(_GOOGLE, args.mirror.rstrip("/") + "/")
        try:
            path = reg.fetch_model(spec, directory, timeout_s=args.timeout, url=url)
        except ModelError as exc:
            failed = True
            print(f"models fetch: {exc}", file=sys.stderr)
            continue
        _emit(args, {"name": name, "ok": True, "path": str(path)}, f"{name}: {path}")
    return 1 if failed else 0
