"""Human-readable tables of a :class:`~supervisor.evaluation.scoring.Report`."""

from __future__ import annotations

from supervisor.evaluation.scoring import LABELS, PREDICTIONS, Outcome, Rates, Report


def _frac(part: int, whole: int) -> str:
    return f"{part / whole:6.1%} {part:>3}/{whole:<3}" if whole else "     -        "


def rates_table(report: Report, heading: str) -> str:
    """One line per source and a pooled line: photos, accuracy, the three rates, detection."""
    head = (f"{'source':34} {'photos':>6}  {'accuracy':>14}  {'missed stop/detected':>20}  "
            f"{'missed stop/all':>15}  {'false motion':>14}  {'false stop':>14}  {'hand found':>14}")
    lines = [heading, head]

    def line(name: str, r: Rates) -> str:
        return (f"{name[:34]:34} {r.photos:>6}  {_frac(r.correct, r.photos)}  "
                f"{_frac(r.missed_stop_detected, r.stop_detected):>20}  "
                f"{_frac(r.missed_stop, r.stop_photos):>15}  {_frac(r.false_motion, r.negatives)}  "
                f"{_frac(r.false_stop, r.negatives)}  {_frac(r.detected, r.photos)}")

    for source, r in report.per_source.items():
        lines.append(line(source, r))
    lines.append(line("ALL (pooled)", report.overall))
    return "\n".join(lines)


def recall_line(rates: Rates) -> str:
    parts = [f"{label} {rates.recall_of(label):.1%} ({right}/{n})"
             for label, (right, n) in rates.recall.items()]
    return "per-class recall: " + ", ".join(parts)


def confusion_table(rates: Rates) -> str:
    width = max(len(p) for p in PREDICTIONS) + 1
    lines = ["label \\ predicted".ljust(18) + "".join(p.rjust(width) for p in PREDICTIONS)]
    for label in LABELS:
        row = rates.confusion[label]
        if sum(row.values()):
            lines.append(label.ljust(18) + "".join(str(row[p]).rjust(width) for p in PREDICTIONS))
    return "\n".join(lines)


def _outcome_line(o: Outcome) -> str:
    where = f" rotated {o.rotation_deg}°" if o.rotation_deg else ""
    direction = f" {o.direction.value}" if o.direction else ""
    expected = f" (expected {o.expected_direction.value})" if o.expected_direction and o.rotation_deg else ""
    notes = f" [{o.sample.notes}]" if o.sample.notes else ""
    look = f", {o.look} look" if o.look not in (None, "first") else ""
    return (f"  {o.sample.file}{where}: {o.sample.label} -> {o.predicted}{direction}{expected} "
            f"{o.confidence:.2f}{look}{notes}")


def format_report(report: Report, worst: int = 20) -> str:
    parts = [
        rates_table(report, "three rates per source (an undetected hand counts as wrong):"),
        "",
        recall_line(report.overall),
        "",
        confusion_table(report.overall),
    ]
    if report.errors:
        parts += ["", f"worst files ({min(worst, len(report.errors))} of {len(report.errors)} errors, "
                      "missed stops first, then false motion, false stops):"]
        parts += [_outcome_line(o) for o in report.errors[:worst]]
    if report.rotated:
        right = sum(o.right_sector for o in report.rotated)
        parts += ["", "pointing photos rotated in 45° steps (undetected counted wrong):"]
        for angle, (n, d, h) in report.per_rotation().items():
            parts.append(f"  {angle:3d}°  hand found {d:3d}/{n}  right sector {h:3d}/{n}")
        parts.append(f"  right sector: {report.sector_rate:.1%} ({right}/{len(report.rotated)})")
    return "\n".join(parts)
