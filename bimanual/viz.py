"""Pictures (matplotlib, drawn off-screen to PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def pyplot():
    """matplotlib.pyplot on the off-screen Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_metric_distributions(table: dict[str, np.ndarray], thresholds: dict[str, tuple[float, float]],
                              output: str | Path, title: str = "") -> None:
    """Box plots of each metric normalised by its (10th, 90th percentile) thresholds, with the
    median marked, like seed 001 Fig. 7."""
    plt = pyplot()
    names = [n for n in table if n in thresholds]
    values = [(v[np.isfinite(v)] - thresholds[n][0]) / (thresholds[n][1] - thresholds[n][0])
              for n, v in ((n, np.asarray(table[n], dtype=float)) for n in names)]
    figure, axis = plt.subplots(figsize=(1.0 + 0.8 * max(len(names), 1), 4.5))
    axis.boxplot(values, showfliers=True, flierprops={"markersize": 2})
    axis.set_xticks(range(1, len(names) + 1), names, rotation=45)
    axis.axhline(0.0, color="grey", linewidth=0.8)
    axis.axhline(1.0, color="grey", linewidth=0.8)
    axis.set_ylabel("normalised value (10th / 90th percentiles)")
    axis.set_title(title or "grasp quality metrics")
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)
