"""``check-config FILE --bench BENCH.json``: the configured latency budget against a measurement.

The ISO/TS 15066 reaction time is ``pipeline_latency_s + control_period_s + bus_latency_s``
(``proximity.separation``); the protective distance grows with it. Up to the CAN frame leaving,
the budget is ``pipeline_latency_s + control_period_s`` (``bus_latency_s`` comes after).
``bench --json`` measured, on the target computer, how old the evidence is when it is published
(capture→evidence for the hands, capture→person for the distances: the pose may come from an
earlier frame) and how long from capture to the first CAN frame that reflects it. A budget
tighter than the measured p99 means the computed protective distance is too short: each such
term is a warning, with the protective distance the measurement would give.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from supervisor.config.schema import SupervisorConfig
from supervisor.errors import SourceError

_PREFERRED_ROWS = ("loop", "pipeline")  # the daemon's own path first, then the pipeline alone


def _p99_s(row: dict[str, Any], column: str) -> float | None:
    value = row.get(column)
    if not isinstance(value, dict) or not isinstance(value.get("p99_ms"), int | float):
        return None
    return float(value["p99_ms"]) / 1000.0


def read_bench(path: Path) -> tuple[str, dict[str, Any]]:
    """The row the budget is checked against (its name and figures).

    Raises:
        SourceError: unreadable, not JSON, or without a ``loop`` or ``pipeline`` row.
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
        f"{path}: no 'loop' or 'pipeline' row (written by `gesture-supervisor bench --json`?)"
    )


def budget_warnings(cfg: SupervisorConfig, bench: Path) -> list[str]:
    """One line per configured term that is tighter than ``bench`` measured (empty: all fit).

    Raises:
        SourceError: see :func:`read_bench`.
    """
    from supervisor.core.zones import separation_distances  # noqa: PLC0415 - CLI starts fast

    name, row = read_bench(bench)
    sep = cfg.proximity.separation
    warnings = []
    evidence = [v for v in (_p99_s(row, "capture_to_evidence"), _p99_s(row, "capture_to_person")) if v]
    if evidence and max(evidence) > sep.pipeline_latency_s:
        measured = max(evidence)
        what = "capture→person" if measured == _p99_s(row, "capture_to_person") else "capture→evidence"
        slower = cfg.proximity.model_copy(
            update={"separation": sep.model_copy(update={"pipeline_latency_s": measured})}
        )
        now, then = separation_distances(cfg.proximity), separation_distances(slower)
        warnings.append(
            f"proximity.separation.pipeline_latency_s {sep.pipeline_latency_s:g} s is tighter than the "
            f"measured {what} p99 {measured:.3f} s ({bench}, row {name}): the protective distance "
            f"would be {then.protective_m:.2f} m, not {now.protective_m:.2f} m"
            + ("" if cfg.proximity.mode.value == "iso_ts_15066" else " (mode explicit: set it by hand)")
        )
    # up to the frame leaving: the evidence budget plus one control period (the bus term is after)
    to_frame = sep.pipeline_latency_s + sep.control_period_s
    to_can = _p99_s(row, "capture_to_can")
    if to_can is not None and to_can > to_frame:
        warnings.append(
            f"pipeline_latency_s + control_period_s = {to_frame:.3f} s is tighter than the measured "
            f"capture→CAN p99 {to_can:.3f} s ({bench}, row {name})"
        )
    return warnings
