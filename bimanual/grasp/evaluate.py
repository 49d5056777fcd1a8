"""The quality report of a contact set given as JSON: the `bimanual quality` job.

A contact set (only ``contacts`` and ``friction`` are required)::

    {"contacts": [{"position": [x, y, z], "normal": [nx, ny, nz], "actuator": 0}],
     "friction": 0.5, "center_of_mass": [0, 0, 0], "torque_scale": 0.1,
     "cone_edges": 8, "force_limits": [1.0, ...], "force_limit_kind": "normal",
     "direction": [fx, fy, fz, tx, ty, tz], "wrench": [fx, fy, fz, tx, ty, tz], "object": "name"}

Per contact, "friction", "torsional_friction", "force_limit", "link" and "finger" may override
the set's values. ``cone_edges`` 0 selects the exact circular cones. ``force_limits`` bound
the normal force (default) or, with ``"force_limit_kind": "magnitude"``, the force's magnitude.
``wrench`` is an external wrench (N, N m) for Q_C3; ``object`` a catalogue object, whose
Object Wrench Space gives Q-alpha - Q-alpha_OWS along ``direction``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual.defaults import CONE_EDGES
from bimanual.errors import InvalidInputError
from bimanual.grasp.contacts import ContactSet
from bimanual.grasp.epsilon import epsilon_incremental
from bimanual.grasp.metrics import contact_set_metrics, q_c3
from bimanual.grasp.ows import object_wrench_space
from bimanual.grasp.normalization import Normalizer
from bimanual.grasp.ray_shooting import q_alpha, unit_direction
from bimanual.grasp.wrench_space import KINDS, GraspWrenchSpace

SET_KEYS = {"contacts", "friction", "center_of_mass", "torque_scale", "cone_edges", "force_limits",
            "force_limit_kind", "direction", "wrench", "object", "torsional_friction", "name"}
MAX_EDGES = 4096            # friction cone edges of a contact set: a finer cone changes nothing measurable
MAX_LABEL = 100_000        # actuator labels
MAX_COORDINATE = 1e3       # m: a contact farther from the origin is a unit mistake
CONTACT_KEYS = {"position", "normal", "actuator", "friction", "torsional_friction", "force_limit", "link", "finger"}
OWS_SAMPLES = 2000
"""Surface points of the object's OWS for Q-alpha - Q-alpha_OWS (even sampling)."""


@dataclass(frozen=True)
class QualityRequest:
    """A parsed contact set file: the contacts, cone edges (None: exact), the unit task
    direction, the external wrench of Q_C3 (N, N m), the object's catalogue name, and one
    finger label per contact (the contacts themselves when the file gives none)."""

    contacts: ContactSet
    edges: int | None
    direction: np.ndarray | None = None
    wrench: np.ndarray | None = None
    object_name: str | None = None
    fingers: tuple = ()


def _vector(value, length: int, what: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise InvalidInputError(f"{what} must be a list of {length} numbers")
    try:
        numbers = [float(v) for v in value]
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what} must be a list of {length} numbers") from None
    if not all(np.isfinite(numbers)):
        raise InvalidInputError(f"{what} contains NaN or infinity")
    return numbers


def _number(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(f"{what} must be a number")
    if not np.isfinite(value):
        raise InvalidInputError(f"{what} is NaN or infinity")
    return float(value)


def contact_set_from_json(spec) -> QualityRequest:
    """Parse one contact set file (see the module doc)."""
    if not isinstance(spec, dict):
        raise InvalidInputError("a contact set must be a JSON object with 'contacts' and 'friction'")
    unknown = set(spec) - SET_KEYS
    if unknown:
        raise InvalidInputError(f"unknown key(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(SET_KEYS))}")
    for key in ("contacts", "friction"):
        if key not in spec:
            raise InvalidInputError(f"the contact set has no '{key}'")
    contacts = spec["contacts"]
    if not isinstance(contacts, list) or not contacts:
        raise InvalidInputError("'contacts' must be a non-empty list")
    friction = _number(spec["friction"], "friction")
    positions, normals, actuators, frictions, torsions, limits, links, fingers = [], [], [], [], [], [], [], []
    set_limits = spec.get("force_limits")
    if set_limits is not None and (not isinstance(set_limits, list) or len(set_limits) != len(contacts)):
        raise InvalidInputError(f"force_limits must list one number per contact ({len(contacts)})")
    for index, contact in enumerate(contacts):
        where = f"contact {index}"
        if not isinstance(contact, dict):
            raise InvalidInputError(f"{where} must be an object with 'position' and 'normal'")
        unknown = set(contact) - CONTACT_KEYS
        if unknown:
            raise InvalidInputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        if "position" not in contact or "normal" not in contact:
            raise InvalidInputError(f"{where} needs 'position' and 'normal'")
        positions.append(_vector(contact["position"], 3, f"{where} position"))
        normal = _vector(contact["normal"], 3, f"{where} normal")
        if np.linalg.norm(normal) < 1e-12:
            raise InvalidInputError(f"{where} normal is a zero vector")
        normals.append(normal)
        actuator = contact.get("actuator", None)
        if actuator is not None and (isinstance(actuator, bool) or not isinstance(actuator, int)
                                     or not 0 <= actuator <= MAX_LABEL):
            raise InvalidInputError(f"{where} actuator must be an integer from 0 to {MAX_LABEL}")
        actuators.append(actuator)
        frictions.append(_number(contact.get("friction", friction), f"{where} friction"))
        torsions.append(_number(contact.get("torsional_friction", spec.get("torsional_friction", 0.0)),
                                f"{where} torsional_friction"))
        limit = contact.get("force_limit", None if set_limits is None else set_limits[index])
        limits.append(1.0 if limit is None else _number(limit, f"{where} force limit"))
        links.append(str(contact.get("link", "")))
        finger = contact.get("finger", index)
        if isinstance(finger, bool) or not isinstance(finger, (int, str)):
            raise InvalidInputError(f"{where} finger must be an integer or a name")
        fingers.append(finger)
    given = [a for a in actuators if a is not None]
    if given and len(given) != len(actuators):
        raise InvalidInputError("give an actuator for every contact or for none")
    center = _vector(spec.get("center_of_mass", [0.0, 0.0, 0.0]), 3, "center_of_mass")
    edges = spec.get("cone_edges", CONE_EDGES)
    if isinstance(edges, bool) or not isinstance(edges, int) or edges < 0 or edges in (1, 2) or edges > MAX_EDGES:
        raise InvalidInputError(f"cone_edges must be an integer from 3 to {MAX_EDGES}, or 0 for the exact cones")
    if np.max(np.abs(positions)) > MAX_COORDINATE or np.max(np.abs(center)) > MAX_COORDINATE:
        raise InvalidInputError(f"contact positions and the centre of mass must lie within {MAX_COORDINATE} m")
    scale = spec.get("torque_scale")
    scale = None if scale is None else _number(scale, "torque_scale")
    kind = spec.get("force_limit_kind", "normal")         # checked by ContactSet.create
    contact_set = ContactSet.create(
        positions, normals, frictions, torsional_friction=torsions, force_limits=limits,
        actuators=np.array(given, dtype=int) if given else None, center_of_mass=center,
        torque_scale=scale, links=links, limit_kind=kind)
    direction = spec.get("direction")
    direction = None if direction is None else unit_direction(_vector(direction, 6, "direction"))
    wrench = spec.get("wrench")
    wrench = None if wrench is None else np.array(_vector(wrench, 6, "wrench"))
    object_name = spec.get("object")
    if object_name is not None and not isinstance(object_name, str):
        raise InvalidInputError("object must be the name of a catalogue object (see `bimanual objects list`)")
    return QualityRequest(contact_set, edges or None, direction, wrench, object_name, tuple(fingers))


def finger_points(contacts: ContactSet, fingers) -> np.ndarray:
    """One point per finger (the mean of its contacts), in the order fingers first appear: the
    first three span the grasp polygon's plane; (k, 3), m."""
    order = list(dict.fromkeys(fingers))
    labels = np.array([order.index(f) for f in fingers])
    return np.array([contacts.positions[labels == k].mean(axis=0) for k in range(len(order))])


def evaluate(contacts: ContactSet, edges: int | None = CONE_EDGES,
             direction: np.ndarray | None = None, wrench: np.ndarray | None = None,
             object_model=None, fingers=()) -> dict:
    """Force closure, epsilon and Q-alpha of GWS_S/F/U, the contact-set metrics and grades;
    Q_C3 when an external wrench is given; Q-alpha - Q-alpha_OWS when an object is given."""
    spaces = {kind: GraspWrenchSpace(contacts, kind, edges) for kind in KINDS}
    tolerance = 1e-10 if edges else 1e-6
    epsilon = {kind: epsilon_incremental(space, tolerance=tolerance).value for kind, space in spaces.items()}
    points = finger_points(contacts, fingers) if fingers else None
    metrics = contact_set_metrics(contacts, edges or CONE_EDGES, finger_points=points)
    if wrench is not None:
        metrics["Q_C3"] = q_c3(contacts, wrench, edges or CONE_EDGES)
    report = {
        "force_closure": bool(epsilon["S"] > 0.0),
        "epsilon": epsilon,
        "metrics": metrics,
        "grades": Normalizer.published().grades(metrics),
        "contacts": contacts.count,
        "actuators": int(contacts.actuation_matrix.shape[0]),
        "torque_scale": contacts.torque_scale,
        "cone_edges": edges or 0,
        "force_limit_kind": contacts.limit_kind,
    }
    if wrench is not None:
        report["wrench"] = [float(v) for v in wrench]
    if direction is not None:
        report["direction"] = [float(v) for v in direction]
        report["q_alpha"] = {kind: q_alpha(space, direction).value for kind, space in spaces.items()}
        if object_model is not None:
            samples, normals = object_model.surface_samples(OWS_SAMPLES)
            ows = object_wrench_space(samples, normals, contacts.center_of_mass, contacts.torque_scale)
            ows_value = q_alpha(ows, direction).value
            report["object"] = object_model.name
            report["q_alpha_ows"] = ows_value
            report["q_alpha_relative"] = {kind: value - ows_value for kind, value in report["q_alpha"].items()}
    return report


def evaluate_json(spec) -> dict:
    """Parse and evaluate one contact set (see the module doc)."""
    request = contact_set_from_json(spec)
    object_model = None
    if request.object_name is not None:
        from bimanual.geometry.objects import catalogue_object

        object_model = catalogue_object(request.object_name)
    report = evaluate(request.contacts, request.edges, request.direction, request.wrench, object_model,
                      request.fingers)
    if isinstance(spec, dict) and "name" in spec:
        report = {"name": str(spec["name"]), **report}
    return report
