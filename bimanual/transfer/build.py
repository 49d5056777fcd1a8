"""Computing the transfer qualities of a database's grasps: what is missing, on all local cores.

Workers each build the object's TransferScene once (P_g, its OWS, Q_g) and the hand model,
then evaluate batches of grasps; the main process alone writes, one transaction per batch, so
a killed run keeps every batch it committed and the same command continues.
"""

from __future__ import annotations

import os

from bimanual.errors import InvalidInputError
from bimanual.workers import batch_results

BATCH = 8
_WORKER: dict = {}


def _setup(hand_data: dict, object_spec, points: int, seed: int, parent_pid: int | None = None) -> None:
    from bimanual.geometry.objects import resolve_object
    from bimanual.kinematics.hands import hand_model_of
    from bimanual.transfer.quality import TransferScene
    from bimanual.workers import exit_with_parent

    if parent_pid is not None:
        exit_with_parent(parent_pid)
    _WORKER.update(hand=hand_model_of(hand_data), scene=TransferScene(resolve_object(object_spec), points, seed))


def _run_batch(grasps: list) -> dict:
    return {g.id: _WORKER["scene"].quality(_WORKER["hand"], g).as_dict() for g in grasps}


def transfer_qualities(db_path: str, hand: str, object_spec, second_hand: str | None = None, points: int = 5000,
                       seed: int = 0, workers: int | None = None, progress=None, cluster=None,
                       apart: bool = False) -> tuple[list[dict], dict]:
    """The four TQ of every grasp of ``hand`` (a bundled hand, a hand file or spec data) on the object
    (a catalogue name, a mesh file or an object spec, as for ``grasps build``) in the database,
    computing the missing ones (with a ``cluster``, bimanual.cluster.RayCluster, as its tasks; on
    ``workers`` processes, default every core, 1: this one unless ``apart``);
    returns ([{"id", "TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP"}], the parameters)."""
    from bimanual.db import GraspDatabase
    from bimanual.geometry.objects import resolve_object
    from bimanual.kinematics.hands import hand_data
    from bimanual.transfer.quality import CONE_EDGES

    if points < 10:
        raise InvalidInputError("give at least 10 object points", ("points",))
    target = resolve_object(object_spec)
    data = dict(hand) if isinstance(hand, dict) else hand_data(hand)
    second = second_hand or data["name"]
    hand_data(second)                                   # an unknown second hand is refused here
    with GraspDatabase(db_path, create=False) as database:
        grasps = database.grasps(data["name"], target.name)
        if not grasps:
            raise InvalidInputError(f"{db_path}: no grasps of {data['name']} on {target.name}; build them into "
                                    "this database first (`grasps build` of this hand and object)", ("db",))
        object_row = database.object_row(target.name)
        if isinstance(object_spec, str):       # the catalogue object with the friction its grasps were built for
            object_spec = {"catalogue": object_spec, "friction": object_row["friction"]}
        parameters = {"points": int(points), "seed": int(seed), "edges": CONE_EDGES,
                      "friction": float(object_row["friction"])}
        done = database.transfer_qualities([g.id for g in grasps], second, parameters)
        missing = [g for g in grasps if g.id not in done]
        if progress is not None:
            progress.total = len(grasps)
            progress.update_to(len(grasps) - len(missing))
        if missing:
            batches = [missing[k:k + BATCH] for k in range(0, len(missing), BATCH)]
            workers = max(1, min(workers or os.cpu_count() or 1, len(batches)))
            arguments = (data, resolve_object(object_spec) if cluster is not None else object_spec, points, seed)
            with batch_results(_setup, arguments, _run_batch, batches, workers, "transfer", cluster,
                               apart) as results:
                for values in results:
                    database.store_transfer_qualities(second, parameters, values)
                    done.update(values)
                    if progress is not None:
                        progress.update(len(values))
    return [{"id": g.id, **{k: done[g.id][k] for k in ("TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP")}} for g in grasps], \
        {**parameters, "second_hand": second}
