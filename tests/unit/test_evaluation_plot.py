"""``evaluate --plot``: the per-source panel is scaled to its data, says each bar's count, tells
"not applicable" (no such photos) from zero, and shows the sources' whole names."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from supervisor.evaluation.plot import _per_source, write_plot
from supervisor.evaluation.scoring import Outcome, Sample, report

LONG = "AryaBhongade/hand-gesture-recognition-with-a-long-name"


def _outcomes() -> list[Outcome]:
    rows = [Outcome(Sample(f"s{i}.jpg", "open_palm", LONG), "open_palm" if i else "unknown")
            for i in range(10)]
    rows += [Outcome(Sample(f"n{i}.jpg", "negative", "other/source"), "unknown") for i in range(8)]
    rows += [Outcome(Sample("n8.jpg", "negative", "other/source"), "open_palm")]
    return rows


def test_the_per_source_panel_reads_as_counts_with_na_apart_from_zero(tmp_path: Path) -> None:
    fig, ax = plt.subplots()
    rep = report(_outcomes())
    _per_source(ax, rep, list(rep.per_source))
    texts = [t.get_text().strip() for t in ax.texts]
    assert "1/10" in texts  # the missed stop of the first source, as a count
    assert "n/a" in texts  # its false-motion rate: it has no negatives
    assert "0/9" in texts  # the other source's false motion: zero, not n/a
    assert ax.get_xlim()[1] < 0.5  # every rate is small: the axis follows them, not 0..1
    assert LONG in [label.get_text() for label in ax.get_yticklabels()]  # the whole name
    legend = ax.get_legend()
    assert legend is not None and len({tuple(p.get_facecolor()) for p in legend.get_patches()}) == 4
    plt.close(fig)
    write_plot(rep, tmp_path / "plot.png")
    assert (tmp_path / "plot.png").read_bytes()[:4] == b"\x89PNG"
