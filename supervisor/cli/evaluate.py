"""``gesture-supervisor evaluate MANIFEST.csv... [--json] [--plot confusion.png]``: score labelled photos.

Every photo listed in the manifest(s) (format: docs/recognition.md) goes
through the real perception pipeline (hand and pose landmarkers, the second and zoom-out looks,
the classifier), as ``detect`` runs it on stills. Printed: the three rates the safety policy
weighs (missed stop, false motion, false stop) per source and pooled, per-class recall, the
confusion matrix, the worst files, and what each extra look added and cost.
``--rotate-pointing`` also scores every pointing photo rotated in 45° steps (expected sector =
labelled direction + rotation).
``--loso`` chooses the classifier's fitted borders on all sources but one, scores the one left
out, for each source, and pools: the figure that counts for photos nobody tuned on.
``--distance [M ...]`` also shows every photo as the camera model's frame of an operator at those
distances (default 1.5, 2, 3, 4 m) and prints the rates by distance
(:mod:`supervisor.evaluation.distance`); with ``--loso`` each photo's frames are classified with
what was chosen without its source, so the distance table is held out too.

Exit codes: 0 after printing; 2 bad input (manifest, config, missing model or photo, a cache
folder that is not safely ours); 1 MediaPipe failed while running. Manifests and the cache are
input, never code (``docs/security.md``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.cli._help import add_command
from supervisor.cli._perception import add_config_argument, load_cli_config

if TYPE_CHECKING:
    from supervisor.config.schema import SupervisorConfig
    from supervisor.evaluation.distance import AtDistance
    from supervisor.evaluation.runner import Case
    from supervisor.evaluation.scoring import Outcome, Sample
    from supervisor.evaluation.sighting import Sighting
    from supervisor.perception.pipeline import PerceptionPipeline


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        sub, "evaluate", "score labelled photos: the three rates, recall, confusion",
        examples=[
            "gesture-supervisor evaluate my_photos/MANIFEST.csv",
            "gesture-supervisor evaluate a/MANIFEST.csv b/MANIFEST.csv --loso --rotate-pointing",
            "gesture-supervisor evaluate MANIFEST.csv --json --plot confusion.png --cache ~/.cache/seen",
            "gesture-supervisor evaluate MANIFEST.csv --distance 2 3 --cache ~/.cache/seen",
        ],
        exit_codes={0: "every photo scored", 1: "MediaPipe failed while running",
                    2: "an unreadable manifest or photo, or missing or wrong models"},
    )  # fmt: skip
    parser.add_argument("manifests", nargs="+", type=Path, metavar="MANIFEST.csv",
                        help="labelled photos (file,label[,direction][,source][,notes])")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", type=Path, metavar="PNG",
                        help="write the confusion matrix and per-source rates")
    parser.add_argument("--rotate-pointing", action="store_true",
                        help="also score every pointing photo rotated in 45° steps")
    parser.add_argument("--loso", action="store_true",
                        help="leave-one-source-out: fit borders on the other sources, score the one left out")
    parser.add_argument("--distance", nargs="*", type=_distance_m, metavar="M",
                        help="also score every photo as an operator at these distances would appear in "
                             "the camera model's frame (default 1.5 2 3 4 m; docs/recognition.md)")
    parser.add_argument("--cache", type=Path, metavar="DIR",
                        help="keep what the pipeline saw in DIR (JSON; DIR must be yours and not "
                             "group/world-writable), so re-scoring is fast")
    parser.add_argument("--allow-outside", action="store_true",
                        help="accept photos outside the manifest's folder (absolute paths, '..', "
                             "symlinks leading out); refused by default")
    parser.add_argument("--worst", type=int, default=20, metavar="N", help="worst files listed (default 20)")
    add_config_argument(parser)
    parser.set_defaults(func=run)


def _distance_m(text: str) -> float:
    """One ``--distance`` value: metres, 0.3-20."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a distance in metres: {text!r}") from None
    if not 0.3 <= value <= 20.0:
        raise argparse.ArgumentTypeError(f"{value:g} m is outside 0.3-20 m")
    return value


def _pipeline_factory(cfg: SupervisorConfig) -> tuple[Callable[[], PerceptionPipeline], str]:
    """A pipeline maker (IMAGE mode, as ``detect`` runs stills) and a key naming its models.

    Raises:
        ModelError: a model file is missing (the message says how to get it).
    """
    from supervisor.perception.landmarkers import RunMode  # noqa: PLC0415
    from supervisor.perception.models import ModelKind, resolve_model  # noqa: PLC0415
    from supervisor.perception.pipeline import PerceptionPipeline  # noqa: PLC0415

    models = cfg.perception.models
    hand = resolve_model(ModelKind.HAND, models).path
    pose = resolve_model(ModelKind.POSE, models).path if cfg.perception.pose.enabled else None

    def factory() -> PerceptionPipeline:
        return PerceptionPipeline(cfg.perception, cfg.proximity, hand_model=hand, pose_model=pose,
                                  mode=RunMode.IMAGE)

    hands = cfg.perception.hands
    looks = (f"second_look={hands.second_look}|zoom_out={hands.zoom_out}|close_up={hands.close_up}|"
             f"far={hands.far}|reread={hands.reread}")
    key = f"{hand}:{hand.stat().st_size}|{pose}|{looks}"
    return factory, key


#: Each extra look: the looks it adds to, and whether it ran / how long it took on a sighting.
_EXTRA_LOOKS: dict[str, tuple[frozenset[str], Callable[[Sighting], bool], Callable[[Sighting], float]]] = {
    "second": (frozenset({"first"}), lambda s: s.second_look_ran, lambda s: s.second_look_s),
    "zoom_out": (frozenset({"first", "second"}), lambda s: s.zoom_out_ran, lambda s: s.zoom_out_s),
    "close_up": (frozenset({"first", "second", "zoom_out"}), lambda s: s.close_up_ran,
                 lambda s: s.close_up_s),
}


def look_summary(sightings: list[Sighting], look: str) -> dict[str, object]:
    """Detection before / after one extra look (``second``, ``zoom_out``, ``close_up``), its cost per
    frame it ran on."""
    from supervisor.evaluation.scoring import NEGATIVE  # noqa: PLC0415

    before, ran, spent = _EXTRA_LOOKS[look]
    after = before | {look}

    def found(rows: list[Sighting], looks: frozenset[str]) -> int:
        return sum(s.found_by(looks) for s in rows)

    upright = [s for s in sightings if s.rotation_deg == 0 and s.sample.label != NEGATIVE]
    rotated = [s for s in sightings if s.sample.label == "pointing" and s.sample.direction is not None]
    negatives = [s for s in sightings if s.rotation_deg == 0 and s.sample.label == NEGATIVE]
    triggered = [s for s in sightings if ran(s)]
    ms = sorted(spent(s) * 1000.0 for s in triggered)
    # On a shared machine absolute times are noise; the ratio to the same frame's first look is not.
    ratios = sorted(spent(s) / s.first_look_s for s in triggered if s.first_look_s > 0)
    return {
        "command_photos": len(upright),
        "command_found_before": found(upright, before),
        "command_found_after": found(upright, after),
        "pointing_views": len(rotated),
        "pointing_found_before": found(rotated, before),
        "pointing_found_after": found(rotated, after),
        "negatives": len(negatives),
        "negatives_found_before": found(negatives, before),
        "negatives_found_after": found(negatives, after),
        "frames": len(sightings),
        "frames_triggered": len(triggered),
        "hands_added": sum(s.looks.count(look) for s in sightings),
        "ms_per_triggered_frame_p50": round(statistics.median(ms), 1) if ms else None,
        "ms_per_triggered_frame_p90": round(ms[int(0.9 * (len(ms) - 1))], 1) if ms else None,
        "cost_vs_first_look_p50": round(statistics.median(ratios), 2) if ratios else None,
    }


def _look_text(name: str, summary: dict[str, object]) -> str:
    s = summary
    cost = (f"{s['ms_per_triggered_frame_p50']} ms p50, {s['ms_per_triggered_frame_p90']} ms p90, "
            f"{s['cost_vs_first_look_p50']}x the frame's first look (p50)"
            if s["frames_triggered"] else "never ran")
    lines = [
        f"{name}: ran on {s['frames_triggered']}/{s['frames']} frames, added {s['hands_added']} hands; "
        f"cost per frame it ran on {cost}",
        f"  command-gesture photos with a hand found: {s['command_found_before']} -> "
        f"{s['command_found_after']} of {s['command_photos']}",
        f"  negatives with a hand found: {s['negatives_found_before']} -> "
        f"{s['negatives_found_after']} of {s['negatives']}",
    ]
    if s["pointing_views"]:
        lines.append(f"  pointing views with a hand found: {s['pointing_found_before']} -> "
                     f"{s['pointing_found_after']} of {s['pointing_views']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from supervisor.errors import (  # noqa: PLC0415
        CacheError,
        ManifestError,
        ModelError,
        ModelLoadError,
        SourceError,
    )
    from supervisor.evaluation import loso, runner, scoring, text  # noqa: PLC0415
    from supervisor.evaluation.manifest import load_manifest  # noqa: PLC0415
    from supervisor.evaluation.sighting_cache import SightingCache  # noqa: PLC0415
    from supervisor.gestures.classifier import DEFAULT_PARAMS  # noqa: PLC0415

    cfg = load_cli_config(args, "evaluate")
    if cfg is None:
        return 2
    try:
        skipped: list[str] = []
        photos = [(s, m.parent / s.file) for m in args.manifests
                  for s in load_manifest(m, skipped, allow_outside=args.allow_outside)]
        factory, key = _pipeline_factory(cfg)
        cache = SightingCache(args.cache, key)
    except (ManifestError, ModelError, CacheError) as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 2
    if skipped:
        print(f"evaluate: skipped {len(skipped)} rows with other labels (first: {skipped[0]})",
              file=sys.stderr)
    try:
        with cache:
            sightings = runner.look_at_photos(
                photos, factory,
                rotate_pointing=args.rotate_pointing,
                cache=cache,
                progress=runner.Progress(len(photos)),
            )
    except SourceError as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 2
    except ModelError as exc:
        print(f"evaluate: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, ModelLoadError) else 1

    if cache.refused:
        print(f"evaluate: --cache {args.cache}: {cache.refused} files were not valid sightings "
              "(looked at again)", file=sys.stderr)
    if cache.unwritten:
        print(f"evaluate: --cache {args.cache}: {cache.unwritten} sightings could not be written "
              "(the next run looks at them again)", file=sys.stderr)
    cases = runner.cases_of(sightings)
    outcomes = runner.classify(cases, DEFAULT_PARAMS)
    report = scoring.report([o for o in outcomes if o.rotation_deg == 0],
                            [o for o in outcomes if args.rotate_pointing and o.sample.direction is not None])
    looks = {"second_look": look_summary(sightings, "second"),
             "zoom_out": look_summary(sightings, "zoom_out"),
             "close_up": look_summary(sightings, "close_up")}
    out: dict[str, object] = {"manifests": [str(m) for m in args.manifests], **report.as_dict(), **looks}
    held_out = held = None
    if args.loso:
        held = loso.leave_one_source_out(cases)
        held_out = scoring.report([o for o in held.outcomes if o.rotation_deg == 0],
                                  [o for o in held.outcomes if args.rotate_pointing and o.sample.direction])
        out["loso"] = {
            **held_out.as_dict(),
            "chosen_borders": {s: loso.borders_of(p) for s, p in held.chosen.items()},
            "all_sources_borders": loso.borders_of(loso.fit_borders(cases)),
            "shipped_borders": loso.borders_of(DEFAULT_PARAMS),
        }
    at_distances = None
    if args.distance is not None:
        try:
            at_distances = _at_distances(
                args, cfg, photos, sightings, factory=factory, key=key,
                classify_cases=None if held is None else lambda cs: loso.classify_held_out(cs, held))
        except (SourceError, CacheError) as exc:
            print(f"evaluate: {exc}", file=sys.stderr)
            return 2
        except ModelError as exc:
            print(f"evaluate: {exc}", file=sys.stderr)
            return 2 if isinstance(exc, ModelLoadError) else 1
        from supervisor.evaluation.distance import distance_rows  # noqa: PLC0415

        out["distance"] = distance_rows(at_distances)
        out["distance_held_out"] = held is not None
    if args.plot is not None:
        from supervisor.evaluation.plot import write_plot  # noqa: PLC0415

        try:
            write_plot(held_out or report, args.plot,
                       "leave-one-source-out (held out)" if held_out else "gesture recognition")
        except OSError as exc:
            print(f"evaluate: --plot {args.plot}: {exc}", file=sys.stderr)
            return 2
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(text.format_report(report, args.worst))
    print()
    print(_look_text("second look", looks["second_look"]))
    print(_look_text("zoom-out look", looks["zoom_out"]))
    print(_look_text("close-up look", looks["close_up"]))
    if held_out is not None:
        loso_out = out["loso"]
        assert isinstance(loso_out, dict)
        print()
        print(text.rates_table(held_out, "LEAVE-ONE-SOURCE-OUT (borders chosen on the other sources; the "
                                         "figure that counts):"))
        print(text.recall_line(held_out.overall))
        if held_out.rotated:
            print(f"rotated pointing, right sector: {held_out.sector_rate:.1%}")
        print(f"borders chosen on all sources: {loso_out['all_sources_borders']}")
        print(f"borders shipped:               {loso_out['shipped_borders']}")
    if at_distances is not None:
        from supervisor.evaluation.distance import distance_table  # noqa: PLC0415

        print()
        print(distance_table(at_distances, held_out=held is not None))
    return 0


def _at_distances(args: argparse.Namespace, cfg: SupervisorConfig, photos: list[tuple[Sample, Path]],
                  sightings: list[Sighting], *, factory: Callable[[], PerceptionPipeline], key: str,
                  classify_cases: Callable[[list[Case]], list[Outcome]] | None) -> list[AtDistance]:
    """``--distance``: every upright photo as an operator at each distance (cached per distance),
    classified by ``classify_cases`` (None: the shipped classifier).

    Raises:
        ModelError, SourceError, CacheError: as for the full-size photos.
    """
    from supervisor.evaluation import distance, runner  # noqa: PLC0415
    from supervisor.evaluation.sighting_cache import SightingCache  # noqa: PLC0415
    from supervisor.proximity.camera import CameraGeometry  # noqa: PLC0415

    distances = tuple(args.distance) or distance.DISTANCES_M
    camera = CameraGeometry.from_config(cfg.proximity.camera)
    caches: list[SightingCache] = []

    def cache_for(d: float) -> SightingCache:
        cache = SightingCache(args.cache, f"{key}|{distance.frame_key(camera, d)}")
        caches.append(cache)
        return cache

    try:
        return distance.look_at_distances(
            photos, sightings, factory, camera, distances, cache_for=cache_for,
            progress=runner.Progress(len(photos) * len(distances)),
            classify_cases=classify_cases or runner.classify)
    finally:
        for cache in caches:
            cache.close()
