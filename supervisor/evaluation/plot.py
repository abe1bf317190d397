"""The confusion matrix and the per-source rates as one picture (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

from supervisor.evaluation.scoring import LABELS, PREDICTIONS, Report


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
    fig, (left, right) = plt.subplots(1, 2, figsize=(15, 6), gridspec_kw={"width_ratios": [1, 1.3]})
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

    series = (
        ("missed stop (of all stop photos)", [report.per_source[s].missed_stop_of_all for s in sources]),
        ("false motion (of negatives)", [report.per_source[s].false_motion_rate for s in sources]),
        ("false stop (of negatives)", [report.per_source[s].false_stop_rate for s in sources]),
        ("error (1 - accuracy)", [1.0 - report.per_source[s].accuracy for s in sources]),
    )
    width = 0.8 / len(series)
    for k, (name, values) in enumerate(series):
        right.bar([i + (k - 1.5) * width for i in range(len(sources))], values, width, label=name)
    right.set_xticks(range(len(sources)), [s.split("/")[-1][:22] for s in sources], rotation=45, ha="right")
    right.set_ylabel("rate")
    right.set_ylim(0, 1)
    right.legend(fontsize=8)
    right.set_title("per source")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
