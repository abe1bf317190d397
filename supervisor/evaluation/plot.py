"""The confusion matrix and the per-source rates as one picture (matplotlib, no display needed)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from supervisor.evaluation.scoring import LABELS, PREDICTIONS, Rates, Report

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def write_plot(report: Report, path: Path, title: str = "gesture recognition") -> None:
    """Write ``path`` (PNG, or any format matplotlib knows from the suffix).

    Raises:
        OSError: the file cannot be written.
    """
    import matplotlib  # noqa: PLC0415 - heavy; only this command needs it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    overall = report.overall
    matrix = [[overall.confusion[label][p] for p in PREDICTIONS] for label in LABELS]
    sources = list(report.per_source)
    # the per-source panel is horizontal, so whole source names fit; it grows with the sources
    height = max(6.0, 0.9 * len(sources) + 1.5)
    fig, (left, right) = plt.subplots(1, 2, figsize=(17, height), gridspec_kw={"width_ratios": [1, 1.4]})
    left.imshow(matrix, cmap="Blues")
    left.set_xticks(range(len(PREDICTIONS)), PREDICTIONS, rotation=45, ha="right")
    left.set_yticks(range(len(LABELS)), LABELS)
    left.set_xlabel("predicted")
    left.set_ylabel("label")
    peak = max(max(row) for row in matrix) or 1
    for i, row in enumerate(matrix):
        for j, count in enumerate(row):
            if count:
                colour = "white" if count > peak / 2 else "black"
                left.text(j, i, str(count), ha="center", va="center", color=colour, fontsize=9)
    left.set_title(f"confusion, {overall.photos} photos, accuracy {overall.accuracy:.1%}")

    _per_source(right, report, sources)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# (legend, colour, count, whole) per rate; whole 0 is "not applicable" (no such photos), not 0 %
_SERIES: tuple[tuple[str, str, Callable[[Rates], tuple[int, int]]], ...] = (
    ("missed stop (of all stop photos)", "tab:red", lambda r: (r.missed_stop, r.stop_photos)),
    ("false motion (of negatives)", "tab:orange", lambda r: (r.false_motion, r.negatives)),
    ("false stop (of negatives)", "tab:blue", lambda r: (r.false_stop, r.negatives)),
    ("error (1 - accuracy)", "tab:grey", lambda r: (r.photos - r.correct, r.photos)),
)


def _per_source(ax: Axes, report: Report, sources: list[str]) -> None:
    """Grouped horizontal bars per source, the axis scaled to the data, each bar labelled with
    its count (``2/12``), and "n/a" where a source has no photos of that kind."""
    from matplotlib.patches import Patch  # noqa: PLC0415
    from matplotlib.ticker import PercentFormatter  # noqa: PLC0415

    bar = 0.8 / len(_SERIES)
    peak = 0.0
    for k, (_name, colour, pick) in enumerate(_SERIES):
        for i, source in enumerate(sources):
            count, whole = pick(report.per_source[source])
            y = i + (k - (len(_SERIES) - 1) / 2) * bar
            if whole == 0:
                ax.text(0.0, y, " n/a", va="center", fontsize=7, color="dimgrey", style="italic")
                continue
            value = count / whole
            peak = max(peak, value)
            ax.barh(y, value, bar, color=colour)
            ax.text(value, y, f" {count}/{whole}", va="center", fontsize=7)
    ax.set_yticks(range(len(sources)), sources, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, max(0.05, peak * 1.3))  # to the data, room for the labels
    ax.xaxis.set_major_formatter(PercentFormatter(1.0))
    ax.set_xlabel("rate (label: count / photos; n/a: no such photos in the source)")
    # every series in the legend in its colour, drawn or not (a source set may have no bar of one)
    ax.legend(handles=[Patch(color=colour, label=name) for name, colour, _ in _SERIES], fontsize=8,
              loc="best")  # fmt: skip
    ax.set_title("per source")
