"""The variability and correlation analyses of a grasp database (the characterisation paper sections 4-5)."""

from __future__ import annotations

import numpy as np

from bimanual.db import GraspDatabase
from bimanual.errors import InvalidInputError
from bimanual.grasp.analysis import correlation_matrices
from bimanual.grasp.metrics import METRIC_NAMES
from bimanual.grasp.normalization import Statistics


def metric_table(database: GraspDatabase, hand: str | None = None, object_name: str | None = None) -> dict[str, np.ndarray]:
    """{metric: values over the stored grasps} for the characterisation paper's ten metrics that are present."""
    grasps = database.grasps(hand, object_name)
    if not grasps:
        raise InvalidInputError(f"{database.path}: no grasps to analyse")
    names = [n for n in METRIC_NAMES if any(n in g.metrics for g in grasps)]
    return {n: np.array([g.metrics.get(n, np.nan) for g in grasps], dtype=float) for n in names}


def variability(table: dict[str, np.ndarray]) -> dict[str, dict]:
    """Per metric: median, mean, sd, min, max, 10th and 90th percentiles and count (Table 7)."""
    result = {}
    for name, values in table.items():
        stats = Statistics.of(values)
        result[name] = {"median": stats.median, "mean": stats.mean, "sd": stats.sd, "min": stats.minimum,
                        "max": stats.maximum, "p10": stats.p10, "p90": stats.p90, "count": stats.count}
    return result


def analyse(database: GraspDatabase, hand: str | None = None,
            object_name: str | None = None) -> tuple[dict, dict[str, np.ndarray]]:
    """The report (variability table, Pearson / Spearman matrices) of the stored grasps, and
    the {metric: values} table it was made from."""
    table = metric_table(database, hand, object_name)
    report = {"grasps": int(len(next(iter(table.values())))), "variability": variability(table)}
    usable = {n: v for n, v in table.items() if np.nanstd(v) > 0}
    if len(usable) >= 2 and report["grasps"] >= 3:
        correlations = correlation_matrices(usable)
        report["correlations"] = {"metrics": list(correlations.names),
                                  "pearson": np.round(correlations.pearson, 4).tolist(),
                                  "spearman": np.round(correlations.spearman, 4).tolist(),
                                  "samples": correlations.samples}
    return report, table


def format_report(report: dict) -> str:
    lines = [f"{report['grasps']} grasps", f"{'metric':8}" + "".join(f"{h:>10}" for h in
             ("median", "mean", "sd", "min", "max", "p10", "p90"))]
    for name, row in report["variability"].items():
        lines.append(f"{name:8}" + "".join(f"{row[k]:10.4f}" for k in ("median", "mean", "sd", "min", "max", "p10", "p90")))
    if "correlations" in report:
        names = report["correlations"]["metrics"]
        for kind in ("pearson", "spearman"):
            lines.append(f"\n{kind.capitalize()} correlation")
            lines.append(f"{'':8}" + "".join(f"{n:>7}" for n in names))
            for name, row in zip(names, report["correlations"][kind]):
                lines.append(f"{name:8}" + "".join(f"{v:7.2f}" for v in row))
    return "\n".join(lines)
