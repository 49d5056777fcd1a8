"""Sensitivity of the metrics to hand placement errors (the characterisation paper, section 6).

Each reference grasp's hand pose is perturbed by Gaussian translations (1 cm) and rotations
(0.1 rad) about the hand's own axes; the hand is closed again from the same preshape and the
grasp evaluated. Variants that start in collision or lose force closure are discarded (the
seed kept about 20 %). Per metric, sigma_x = sqrt(sum (x_i - x_0)^2 / n_v) over a
reference's variants (the root-mean-square form, which settles as variants are added; the
paper's printed (1 / n_v) sqrt(sum (x_i - x_0)^2) beside it), SI the mean over the references
(one object), and GSI_N = 100 SI / (T_max - T_min) with the metric's thresholds.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace

import numpy as np

from bimanual.grasp.analysis import sensitivity_index
from bimanual.spatial import random_small_rotation
from bimanual.synthesis.grasps import synthesize


PERTURBATION = {"translation_sigma": 0.01, "rotation_sigma": 0.1}   # m, rad: the paper's (section 6)


def perturbed_poses(object_T_hand: np.ndarray, rng: np.random.Generator, count: int,
                    translation_sigma: float = PERTURBATION["translation_sigma"],
                    rotation_sigma: float = PERTURBATION["rotation_sigma"]) -> np.ndarray:
    """(count, 4, 4) poses object_T_hand @ delta, delta a Gaussian motion in the hand frame."""
    poses = np.repeat(np.asarray(object_T_hand, dtype=float)[None], count, axis=0)
    for k in range(count):
        delta = np.eye(4)
        delta[:3, :3] = random_small_rotation(rng, rotation_sigma)
        delta[:3, 3] = rng.normal(0.0, translation_sigma, 3)
        poses[k] = poses[k] @ delta
    return poses


@dataclass
class SensitivityResult:
    """Per metric SI (metric units) with the root-mean-square sigma_x (it settles as variants
    are added); the share of variants kept (force closure, no initial collision); the variants
    generated and kept; and per metric SI with sigma_x as the paper prints it (it shrinks as
    1/sqrt(variants))."""

    si: dict[str, float]
    kept_share: float
    generated: int
    kept: int
    si_printed: dict[str, float] = field(default_factory=dict)
    references: dict[str, list[float]] = field(default_factory=dict)
    variants: dict[str, list[list[float]]] = field(default_factory=dict)   # per reference, as generated (nan: dropped)

    @classmethod
    def of(cls, reference_metrics: list[dict], variant_metrics: list[list[dict | None]]) -> "SensitivityResult":
        """The study of references with these metrics and, per reference, its variants' metrics
        in the order generated (None: a variant dropped)."""
        names = sorted({name for metrics in reference_metrics for name in metrics})
        generated = sum(len(variants) for variants in variant_metrics)
        kept = sum(v is not None for variants in variant_metrics for v in variants)
        result = cls({}, kept / generated if generated else 0.0, generated, kept, {},
                     {name: [metrics.get(name, np.nan) for metrics in reference_metrics] for name in names},
                     {name: [[np.nan if v is None else v.get(name, np.nan) for v in variants]
                             for variants in variant_metrics] for name in names})
        count = max((len(v) for v in variant_metrics), default=0)
        result.si, result.si_printed = result.si_of_first(count), result.si_of_first(count, "printed")
        return result

    def si_of_first(self, count: int, form: str = "rms") -> dict[str, float]:
        """Per metric SI over the first ``count`` variations generated of each reference (those
        kept among them): the paper's Fig. 9 set sizes, from one run of the largest."""
        si = {}
        for name, per_reference in self.variants.items():
            kept = [(x0, [v for v in values[:count] if np.isfinite(v)])
                    for x0, values in zip(self.references[name], per_reference)]
            kept = [(x0, values) for x0, values in kept if values]
            if kept:
                si[name] = sensitivity_index([x0 for x0, _ in kept], [values for _, values in kept], form)
        return si


def variant_metrics(hand, target, target_body, reference, variations: int, rng: np.random.Generator,
                    area_max: float | None = None) -> list[dict | None]:
    """The metrics of each of ``variations`` perturbed copies of the reference Grasp, closed
    again from its preshape, in the order generated (None: dropped, out of force closure or
    starting in collision). The poses are drawn in turn from ``rng``: the first n of a longer
    run are a run of n."""
    metrics = []
    for pose in perturbed_poses(reference.object_T_hand, rng, variations):
        variant = synthesize(hand, target, target_body, replace(reference.hypothesis, object_T_hand=pose), area_max)
        metrics.append(dict(variant.metrics) if variant is not None and variant.force_closure else None)
    return metrics


def sensitivity_study(hand, target, target_body, references: list, variations: int = 50, seed: int = 0,
                      area_max: float | None = None) -> SensitivityResult:
    """Perturb each reference Grasp ``variations`` times, re-close, and compute SI per metric."""
    rng = np.random.default_rng(seed)
    return SensitivityResult.of([grasp.metrics for grasp in references],
                                [variant_metrics(hand, target, target_body, grasp, variations, rng, area_max)
                                 for grasp in references])


# -- the study of many references, on all cores or a Ray cluster, stored as it goes ----------
_STUDY: dict = {}


def _setup_study(approach, seed: int, parent_pid: int | None = None) -> None:
    from bimanual.workers import exit_with_parent

    if parent_pid is not None:
        exit_with_parent(parent_pid)
    _STUDY.clear()
    _STUDY.update(approach=approach, seed=seed)


def _pair_context(hand_name: str, object_spec) -> dict:
    """The hand, object, collision body, open-hand area and hypotheses of a pair, loaded once
    per worker for the pair its last task was of."""
    from bimanual.geometry.objects import resolve_object
    from bimanual.kinematics.hands import hand_model
    from bimanual.synthesis.approach import HypothesisSet
    from bimanual.synthesis.grasps import open_hand_area

    key = (hand_name, json.dumps(object_spec, sort_keys=True))
    if _STUDY.get("key") != key:
        hand, target = hand_model(hand_name), resolve_object(object_spec)
        _STUDY.update(key=key, hand=hand, target=target, body=target.collision_body(), area=open_hand_area(hand),
                      hypotheses=HypothesisSet(target.mesh, hand.spec, _STUDY["approach"], _STUDY["seed"]))
    return _STUDY


def _run_reference(task: tuple) -> dict | None:
    """One reference grasp's study: its hypothesis closed again, then its variants (see
    :func:`study_references`)."""
    hand_name, object_spec, hypothesis, variations = task
    pair = _pair_context(hand_name, object_spec)
    reference = synthesize(pair["hand"], pair["target"], pair["body"], pair["hypotheses"][hypothesis], pair["area"])
    if reference is None or not reference.force_closure:
        return None
    rng = np.random.default_rng([_STUDY["seed"], hypothesis])
    return {"reference": dict(reference.metrics),
            "variants": variant_metrics(pair["hand"], pair["target"], pair["body"], reference, variations, rng,
                                        pair["area"])}


def study_references(db_path: str, references: list, object_specs: dict, approach, variations: int, seed: int = 0,
                     workers: int | None = None, cluster=None, progress=None) -> dict:
    """The sensitivity study of stored reference grasps (bimanual.db.StoredGrasp, of builds
    with ``approach`` and ``seed``): {grasp id: {"reference": its metrics, "variants": the
    metrics of its ``variations`` variants, None where dropped}, or None where the reference
    closed again is not in force closure}. Each reference's perturbations are drawn from its
    own generator (seed, hypothesis), so the result does not depend on the order or the
    worker. References run on ``workers`` processes (default every core) or a Ray
    ``cluster``; each result is stored in the database as it arrives, and those stored
    before (with as many variants or more) are read back: a killed study continues.
    ``object_specs``: {object name: its spec (bimanual.geometry.objects.resolve_object)}."""
    from bimanual.db import GraspDatabase
    from bimanual.workers import batch_results

    key = {"seed": seed, **PERTURBATION}
    with GraspDatabase(db_path, create=False) as database:
        stored = database.variants([grasp.id for grasp in references], key)
        found = {i: v if v is None else {**v, "variants": v["variants"][:variations]}
                 for i, v in stored.items() if v is None or len(v["variants"]) >= variations}
        missing = sorted((g for g in references if g.id not in found), key=lambda g: (g.hand, g.object, g.id))
        if progress is not None:
            progress.update_to(len(references) - len(missing))
        if missing:
            tasks = [(g.hand, object_specs[g.object], g.hypothesis, variations) for g in missing]
            with batch_results(_setup_study, (approach, seed), _run_reference, tasks,
                               max(1, workers or os.cpu_count() or 1), "sensitivity", cluster) as results:
                for grasp, result in zip(missing, results):
                    database.store_variants(grasp.id, key, result)
                    found[grasp.id] = result
                    if progress is not None:
                        progress.update(1)
    return {grasp.id: found[grasp.id] for grasp in references}
