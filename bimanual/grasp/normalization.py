"""Normalisation thresholds and grades of the quality metrics (the characterisation paper, section 4).

Q_N = (Q - T_min) / (T_max - T_min) (eq. 1) with thresholds from one of three methods:
"full_range" (min, max), "soft_statistics" (mean - sd, mean + sd) or "percentiles"
(10th, 90th). The published statistics of Table 7 are the defaults (percentiles, as the seed
recommends); thresholds can be recomputed from any table of metric values. Grades (Table 5):
bad below 0, fair from 0 to the normalised median, good up to 1, great above 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError

METHODS = ("full_range", "soft_statistics", "percentiles")
GRADES = ("bad", "fair", "good", "great")

# The characterisation paper, Table 7: median, mean, sd, min, max, 10th and 90th percentiles per metric.
TABLE_7 = {
    "Q_A1": (0.3137, 0.4218, 0.3747, 0.0000, 1.8773, 0.0398, 0.9820),
    "Q_A2": (3.4270, 12.9225, 24.4199, 0.0000, 735.5761, 0.0671, 35.6456),
    "Q_A3": (0.1486, 0.2104, 0.2131, 0.0000, 0.9997, 0.0267, 0.4323),
    "Q_B1": (0.6175, 0.5808, 0.2248, -0.1365, 0.9987, 0.2764, 0.8423),
    "Q_B2": (0.0770, 0.0953, 0.0732, 0.0000, 0.9992, 0.0237, 0.1907),
    "Q_B3": (0.4653, 0.4668, 0.1666, 0.0001, 0.9988, 0.2648, 0.6892),
    "Q_C1": (0.0136, 0.0282, 0.0364, 0.0000, 0.2804, 0.0000, 0.0803),
    "Q_C2": (0.0104, 0.0200, 0.0271, 0.0000, 0.9988, 0.0013, 0.0499),
    "Q_D1": (0.3925, 0.4689, 0.2430, 0.0000, 1.0000, 0.2116, 0.8636),
    "Q_D2": (0.0021, 0.0528, 0.1381, 0.0000, 0.9954, 0.0000, 0.1839),
}

# The characterisation paper, Table 5: the fair/good boundary of the normalised value per metric.
TABLE_5_FAIR_GOOD = {
    "Q_A1": 0.2887, "Q_A2": 0.0944, "Q_A3": 0.3018, "Q_B1": 0.6103, "Q_B2": 0.3092,
    "Q_B3": 0.4679, "Q_C1": 0.1684, "Q_C2": 0.1886, "Q_D1": 0.3015, "Q_D2": 0.0147,
}


@dataclass(frozen=True)
class Statistics:
    """The variability statistics of one metric (one row of Table 7)."""

    median: float
    mean: float
    sd: float
    minimum: float
    maximum: float
    p10: float
    p90: float
    count: int = 0

    @classmethod
    def of(cls, values) -> "Statistics":
        values = np.asarray(values, dtype=float)
        values = values[np.isfinite(values)]
        if len(values) == 0:
            raise InvalidInputError("no finite metric values to take statistics of")
        return cls(float(np.median(values)), float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else 0.0,
                   float(np.min(values)), float(np.max(values)), float(np.percentile(values, 10)),
                   float(np.percentile(values, 90)), len(values))

    def thresholds(self, method: str = "percentiles") -> tuple[float, float]:
        """(T_min, T_max) by one of METHODS."""
        if method == "full_range":
            return self.minimum, self.maximum
        if method == "soft_statistics":
            return self.mean - self.sd, self.mean + self.sd
        if method == "percentiles":
            return self.p10, self.p90
        raise InvalidInputError(f"unknown threshold method {method!r}; use one of {', '.join(METHODS)}")


PUBLISHED_STATISTICS = {name: Statistics(*row, count=0) for name, row in TABLE_7.items()}


def normalize(value, thresholds: tuple[float, float]):
    """Q_N = (Q - T_min) / (T_max - T_min), eq. 1 (array or scalar)."""
    lower, upper = thresholds
    if not upper > lower:
        raise InvalidInputError(f"thresholds must satisfy T_max > T_min, got {lower}, {upper}")
    return (np.asarray(value, dtype=float) - lower) / (upper - lower)


def grade(normalized: float, fair_good: float) -> str:
    """Table 5's grade of a normalised value: bad < 0 <= fair < boundary <= good <= 1 < great."""
    if not np.isfinite(normalized):
        raise InvalidInputError("cannot grade a NaN metric value")
    if normalized < 0:
        return "bad"
    if normalized < fair_good:
        return "fair"
    return "good" if normalized <= 1 else "great"


@dataclass(frozen=True)
class Normalizer:
    """Thresholds and grade boundaries for a set of metrics.

    Build it from the published tables (:meth:`published`) or from your own table of
    metric values (:meth:`from_values`), where the fair/good boundary is the normalised median.
    """

    thresholds: dict[str, tuple[float, float]]
    fair_good: dict[str, float]

    @classmethod
    def published(cls, method: str = "percentiles") -> "Normalizer":
        thresholds = {name: stats.thresholds(method) for name, stats in PUBLISHED_STATISTICS.items()}
        if method == "percentiles":
            boundaries = dict(TABLE_5_FAIR_GOOD)
        else:
            boundaries = {name: float(normalize(PUBLISHED_STATISTICS[name].median, thresholds[name]))
                          for name in thresholds}
        return cls(thresholds, boundaries)

    @classmethod
    def from_values(cls, table: dict[str, np.ndarray], method: str = "percentiles") -> "Normalizer":
        thresholds, boundaries = {}, {}
        for name, values in table.items():
            stats = Statistics.of(values)
            lower, upper = stats.thresholds(method)
            if not upper > lower:
                continue   # a constant metric cannot be normalised
            thresholds[name] = (lower, upper)
            boundaries[name] = float(normalize(stats.median, (lower, upper)))
        return cls(thresholds, boundaries)

    def normalize(self, metrics: dict[str, float]) -> dict[str, float]:
        """Normalised values of the metrics this normaliser has thresholds for."""
        return {name: float(normalize(value, self.thresholds[name]))
                for name, value in metrics.items() if name in self.thresholds}

    def grades(self, metrics: dict[str, float]) -> dict[str, str]:
        """Table 5 grades of the metrics this normaliser knows."""
        return {name: grade(value, self.fair_good[name]) for name, value in self.normalize(metrics).items()}
