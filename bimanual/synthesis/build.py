"""Building a grasp database: hypotheses in batches, on all local cores, resumable.

The hypotheses of a (hand, object, seed, parameters) are enumerated in a fixed shuffled order;
the database records how many have been processed. Workers close and evaluate batches; the
main process stores each batch with the counters in one transaction, in order, so a killed
build resumes exactly where its last batch ended. The build stops at the target number of
force-closure grasps (the last batch is cut at that grasp) or when the hypotheses run out.
"""

from __future__ import annotations

import hashlib
import os
import time
from dataclasses import asdict

import numpy as np

from bimanual.db import GraspDatabase, grasp_row
from bimanual.defaults import GRASP_BATCH
from bimanual.errors import InvalidInputError
from bimanual.geometry.objects import resolve_object
from bimanual.synthesis.approach import ApproachParameters, HypothesisSet
from bimanual.workers import batch_results

_WORKER: dict = {}


def mesh_sha256(mesh) -> str:
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def _setup(hand_spec: dict, object_spec, parameters: dict, seed: int, parent_pid: int | None = None) -> None:
    from bimanual.kinematics.hands import hand_model_of
    from bimanual.synthesis.grasps import open_hand_area
    from bimanual.workers import exit_with_parent

    if parent_pid is not None:
        exit_with_parent(parent_pid)

    hand = hand_model_of(hand_spec)
    target = resolve_object(object_spec)
    parameters = {key: tuple(value) if isinstance(value, list) else value for key, value in parameters.items()}
    _WORKER.update(hand=hand, target=target, body=target.collision_body(), area=open_hand_area(hand),
                   hypotheses=HypothesisSet(target.mesh, hand.spec, ApproachParameters(**parameters), seed),
                   names=(hand.spec.name, target.name))


def _run_batch(span: tuple[int, int]) -> tuple[int, int, list, float]:
    """Close and evaluate hypotheses [first, first + count): per hypothesis (index, is a
    grasp, row of a force-closure grasp or None)."""
    from bimanual.synthesis.grasps import synthesize

    first, count = span
    start = time.perf_counter()
    outcomes = []
    for index in range(first, first + count):
        grasp = synthesize(_WORKER["hand"], _WORKER["target"], _WORKER["body"], _WORKER["hypotheses"][index],
                           _WORKER["area"])
        row = grasp_row(grasp, *_WORKER["names"]) if grasp is not None and grasp.force_closure else None
        outcomes.append((index, grasp is not None, row))
    return first, count, outcomes, time.perf_counter() - start


def _parameters_dict(parameters: ApproachParameters) -> dict:
    """The parameters as recorded with a build (JSON values). The default order and alpha
    sampling are left out, as before they could be chosen, so that the builds of earlier
    databases resume."""
    values = asdict(parameters)
    for name in ("order", "alpha_sampling"):
        if values[name] == getattr(ApproachParameters, name):
            del values[name]
    return {key: (list(value) if isinstance(value, tuple) else value) for key, value in values.items()}


def build_grasps(hand, object_spec, db_path: str, target_count: int, seed: int = 0,
                 parameters: ApproachParameters | None = None, workers: int | None = None, batch: int = GRASP_BATCH,
                 progress=None, cluster=None, apart: bool = False) -> dict:
    """Fill the database with ``target_count`` force-closure grasps of a hand on an object.

    ``hand`` is a bundled hand's name, a hand file's path, or a hand spec as JSON data (see
    bimanual.kinematics.hands.hand_data); ``object_spec`` a catalogue name or a user-mesh dict
    (see :func:`resolve_object`).
    With a ``cluster`` (bimanual.cluster.RayCluster) the batches run as its tasks (the object
    and hand reach them once, through its object store) and this process alone writes. ``workers``:
    processes (default every core; 1: this process, unless ``apart``).
    Returns the build's totals {"hypotheses", "grasps", "force_closure", "seconds"}: hypotheses
    processed, closed grasps with at least two contacts, force-closure grasps stored, and the
    batch seconds spent, over every run of this build; and of this run "batches" computed and
    "write_seconds" spent storing them.
    """
    from bimanual.kinematics.hands import hand_data, hand_model_of
    from bimanual.kinematics.models import file_sha256

    if target_count < 1:
        raise InvalidInputError("the target count of grasps must be at least 1", ("target_count",))
    parameters = parameters or ApproachParameters()
    parameter_values = _parameters_dict(parameters)
    spec_data = hand_data(hand) if isinstance(hand, str) else dict(hand)
    hand = hand_model_of(spec_data)
    hand_name = hand.spec.name
    target = resolve_object(object_spec)
    object_name = target.name
    hypotheses = HypothesisSet(target.mesh, hand.spec, parameters, seed)
    with GraspDatabase(db_path) as database:
        database.register_object(object_name, target.mass, target.center_of_mass, target.friction, target.radius,
                                 mesh_sha256(target.mesh), target.source)
        database.register_hand(hand_name, hand.spec.robot, hand.urdf, file_sha256(hand.urdf),
                               {"torque_source": hand.spec.torque_source, "closure_rule": hand.spec.closure_rule,
                                "torque_limits": {**hand.spec.torque_limits,
                                                  **{m: limit for m, limit in hand.spec.motors.values()}},
                                "limits_source": hand.spec.limits_source})
        build = database.build(hand_name, object_name, seed, parameter_values, len(hypotheses))
        done, grasps, stored = build["hypotheses_done"], build["grasps"], build["force_closure"]
        batches, write_seconds = 0, 0.0
        spans = [(first, min(batch, len(hypotheses) - first)) for first in range(done, len(hypotheses), batch)]
        if progress is not None:
            progress.update_to(min(stored, target_count))
        if stored < target_count and spans:
            workers = max(1, workers or os.cpu_count() or 1)
            arguments = (spec_data, target if cluster is not None else object_spec, parameter_values, seed)
            with batch_results(_setup, arguments, _run_batch, spans, workers, "build", cluster,
                               apart) as results:
                for first, count, outcomes, seconds in results:
                    rows, closed, used = [], 0, count
                    for index, is_grasp, row in outcomes:
                        closed += is_grasp
                        if row is not None:
                            rows.append(row)
                            if stored + len(rows) == target_count:
                                used = index + 1 - first
                                break
                    started = time.perf_counter()
                    database.commit_batch(build["id"], first, used, rows, closed, seconds * used / count)
                    batches, write_seconds = batches + 1, write_seconds + time.perf_counter() - started
                    grasps, stored = grasps + closed, stored + len(rows)
                    if progress is not None:
                        progress.update_to(stored)
                    if stored >= target_count:
                        break
        build = database.build(hand_name, object_name, seed, parameter_values, len(hypotheses))
    return {"hypotheses": build["hypotheses_done"], "grasps": build["grasps"],
            "force_closure": build["force_closure"], "seconds": round(build["seconds"], 3),
            "hypotheses_total": build["hypotheses_total"], "batches": batches,
            "write_seconds": round(write_seconds, 4)}
