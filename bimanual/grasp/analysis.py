"""Analyses of a table of grasps and metrics (the characterisation paper sections 5-6, León et al. Table 2).

* Pearson and Spearman correlation matrices between metrics.
* Sensitivity: for a reference grasp x_0 and its n_v perturbed variants x_i,
  sigma_x = (1 / n_v) sqrt(sum (x_i - x_0)^2); SI = mean sigma_x over an object's reference
  grasps; GSI = mean SI over objects; GSI_N = 100 GSI / (T_max - T_min) percent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.errors import InvalidInputError


@dataclass(frozen=True)
class Correlations:
    """Correlation matrices over the metrics in ``names`` (rows with a non-finite value dropped)."""

    names: tuple[str, ...]
    pearson: np.ndarray
    spearman: np.ndarray
    samples: int


def correlation_matrices(table: dict[str, np.ndarray]) -> Correlations:
    """Pearson and Spearman matrices of a {metric: values per grasp} table."""
    from scipy.stats import spearmanr

    names = tuple(table)
    if len(names) < 2:
        raise InvalidInputError("correlations need at least two metrics")
    data = np.column_stack([np.asarray(table[name], dtype=float) for name in names])
    data = data[np.all(np.isfinite(data), axis=1)]
    if len(data) < 3:
        raise InvalidInputError("correlations need at least three grasps with every metric finite")
    with np.errstate(invalid="ignore", divide="ignore"):
        pearson = np.corrcoef(data, rowvar=False)
        spearman = spearmanr(data).statistic
    if np.ndim(spearman) == 0:          # two metrics: scipy gives the coefficient, not the matrix
        spearman = np.array([[1.0, spearman], [spearman, 1.0]])
    return Correlations(names, pearson, spearman, len(data))


DEVIATION_FORMS = ("rms", "printed")


def variation_deviation(reference: float, variants, form: str = "rms") -> float:
    """sigma_x of a reference grasp's variants (the characterisation paper, section 6.1).

    ``form="rms"``: sqrt(sum_i (x_i - x_0)^2 / n_v), the root-mean-square deviation, which
    settles as variants are added (the paper's Fig. 9 has GSI_N settle from 50 variations on);
    ``form="printed"``: (1 / n_v) sqrt(sum_i (x_i - x_0)^2) as the paper prints it, which
    shrinks as 1/sqrt(n_v) with the number of variants."""
    variants = np.asarray(variants, dtype=float)
    if variants.ndim != 1 or len(variants) == 0:
        raise InvalidInputError("a reference grasp needs at least one variant")
    if form not in DEVIATION_FORMS:
        raise InvalidInputError(f"unknown deviation form {form!r}; use one of {', '.join(DEVIATION_FORMS)}")
    squares = float(np.sum((variants - reference) ** 2))
    return float(np.sqrt(squares / len(variants)) if form == "rms" else np.sqrt(squares) / len(variants))


def sensitivity_index(references, variants, form: str = "rms") -> float:
    """SI of one object: the mean sigma_x over its reference grasps.

    Args:
        references: (n,) metric value of each reference grasp.
        variants: n sequences, the metric values of each reference's variants.
        form: the sigma_x of :func:`variation_deviation` ("rms" or "printed").
    """
    references = np.asarray(references, dtype=float)
    if len(references) != len(variants) or len(references) == 0:
        raise ValueError("one list of variants is needed per reference grasp")
    return float(np.mean([variation_deviation(x0, xs, form) for x0, xs in zip(references, variants)]))


def global_sensitivity_index(indices_per_object) -> float:
    """GSI: the mean of the objects' SI."""
    indices = np.asarray(indices_per_object, dtype=float)
    if len(indices) == 0:
        raise InvalidInputError("GSI needs at least one object")
    return float(np.mean(indices))


def normalized_gsi(gsi: float, thresholds: tuple[float, float]) -> float:
    """GSI_N = 100 GSI / (T_max - T_min), in percent."""
    lower, upper = thresholds
    if not upper > lower:
        raise InvalidInputError("GSI_N needs T_max > T_min")
    return 100.0 * gsi / (upper - lower)
