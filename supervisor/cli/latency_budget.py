"""``check-config FILE --bench BENCH.json``: the configured latency budget against a measurement.

The ISO/TS 15066 reaction time is ``pipeline_latency_s + control_period_s + bus_latency_s``
(``proximity.separation``); the protective distance grows with it. Up to the CAN frame leaving,
the budget is ``pipeline_latency_s + control_period_s`` (``bus_latency_s`` comes after).
``bench --json`` measured, on the target computer, how old the evidence is when it is published
(capture→evidence for the hands, capture→person for the distances: the pose may come from an
earlier frame) and how long from capture to the first CAN frame that reflects it. A budget
tighter than the measured p99 plus :data:`MEASUREMENT_MARGIN_S` means the computed protective
distance is too short: each such term is refused (exit 2), with the protective distance the
measurement would give; the envelope (``--show``) is then computed with the measured p99 plus
the margin.

The margin: a p99 of one run rests on its slowest 1 % of frames (6 of a 20 s run at 30 frames/s)
and moves with the machine's load: on the 2-core development machine two CPU hogs moved the
paced p99 from 0.114 s to 0.138 s (docs/performance.md). 50 ms is twice that move.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from supervisor.config.schema import SupervisorConfig
from supervisor.errors import SourceError

# the daemon's own path at a camera's pace first, then as fast as frames decode, then the pipeline
_PREFERRED_ROWS = ("paced", "loop", "pipeline")
#: Added to a measured p99 before it is compared with, or used as, the latency budget (see above).
MEASUREMENT_MARGIN_S = 0.05


def _p99_s(row: dict[str, Any], column: str) -> float | None:
    value = row.get(column)
    if not isinstance(value, dict) or not isinstance(value.get("p99_ms"), int | float):
        return None
    return float(value["p99_ms"]) / 1000.0


def read_bench(path: Path) -> tuple[str, dict[str, Any]]:
    """The row the budget is checked against (its name and figures).

    Raises:
        SourceError: unreadable, not JSON, or without a ``paced``, ``loop`` or ``pipeline`` row.
    """
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SourceError(f"{path}: cannot be read as a bench report ({exc})") from exc
    listed = report.get("rows", []) if isinstance(report, dict) else []
    rows = {r.get("name"): r for r in listed if isinstance(r, dict)} if isinstance(listed, list) else {}
    for name in _PREFERRED_ROWS:
        if name in rows:
            return name, rows[name]
    raise SourceError(
        f"{path}: no 'paced', 'loop' or 'pipeline' row (written by `gesture-supervisor bench --json`?)"
    )


def measured_latency_s(bench: Path) -> float | None:
    """The measured p99 age of the evidence the core decides on (hands or persons, the older),
    plus :data:`MEASUREMENT_MARGIN_S`.

    Raises:
        SourceError: see :func:`read_bench`.
    """
    _, row = read_bench(bench)
    measured = _row_latency_s(row)
    return None if measured is None else measured + MEASUREMENT_MARGIN_S


def _row_latency_s(row: dict[str, Any]) -> float | None:
    evidence = [v for v in (_p99_s(row, "capture_to_evidence"), _p99_s(row, "capture_to_person")) if v]
    return max(evidence) if evidence else None


def budget_problems(cfg: SupervisorConfig, bench: Path) -> list[tuple[tuple[str | int, ...], str]]:
    """(YAML path, message) per configured term tighter than ``bench`` measured (empty: all fit).

    The latency term is what the robot measured, not a guess: a budget below the measured p99
    makes every protective distance too short, so ``check-config --bench`` refuses it.

    Raises:
        SourceError: see :func:`read_bench`.
    """
    name, row = read_bench(bench)
    return row_warnings(cfg, name, row, str(bench))


def pick_row(rows: list[dict[str, Any]]) -> tuple[str, dict[str, Any]] | None:
    """The row a budget is judged on: the full loop, else the pipeline alone, else none."""
    by_name = {r.get("name"): r for r in rows}
    return next(((n, by_name[n]) for n in _PREFERRED_ROWS if n in by_name), None)


def row_warnings(
    cfg: SupervisorConfig, name: str, row: dict[str, Any], bench: str
) -> list[tuple[tuple[str | int, ...], str]]:
    """:func:`budget_problems` for one row of a report (``bench`` names where it comes from)."""
    from supervisor.core.zones import separation_distances  # noqa: PLC0415 - CLI starts fast

    sep = cfg.proximity.separation
    key: tuple[str | int, ...] = ("proximity", "separation", "pipeline_latency_s")
    problems: list[tuple[tuple[str | int, ...], str]] = []
    measured = _row_latency_s(row)
    needed = None if measured is None else measured + MEASUREMENT_MARGIN_S
    if measured is not None and needed is not None and needed > sep.pipeline_latency_s + 1e-9:
        what = "capture→person" if measured == _p99_s(row, "capture_to_person") else "capture→evidence"
        slower = cfg.proximity.model_copy(
            update={"separation": sep.model_copy(update={"pipeline_latency_s": needed})}
        )
        now = separation_distances(cfg.proximity, cfg.can.limits)
        then = separation_distances(slower, cfg.can.limits)
        problems.append((key,
            f"{sep.pipeline_latency_s:g} s is tighter than the measured {what} p99 {measured:.3f} s "
            f"plus the {MEASUREMENT_MARGIN_S:g} s margin ({bench}, row {name}): the protective distance "
            f"would be {then.protective_m:.2f} m, not {now.protective_m:.2f} m (full speed from "
            f"{then.full_speed_m:.2f} m, not {now.full_speed_m:.2f} m); set it to at least {needed:.3f}"
            + ("" if cfg.proximity.mode.value == "iso_ts_15066" else " (explicit zones: set them by hand)"),
        ))  # fmt: skip
    # up to the frame leaving: the evidence budget plus one control period (the bus term is after)
    to_frame = sep.pipeline_latency_s + sep.control_period_s
    to_can = _p99_s(row, "capture_to_can")
    if to_can is not None and to_can > to_frame:
        problems.append((key,
            f"{sep.pipeline_latency_s:g} s: pipeline_latency_s + control_period_s = {to_frame:.3f} s is "
            f"tighter than the measured capture→CAN p99 {to_can:.3f} s ({bench}, row {name}); set it to "
            f"at least {to_can - sep.control_period_s:.3f}",
        ))  # fmt: skip
    return problems
