"""The grasp database: SQLite (WAL), one transaction per batch, resumable builds.

Tables: ``meta`` (schema version), ``objects`` and ``hands`` (identity: mass, friction,
torque scale, mesh hash; robot, URDF path and hash, the spec), ``builds`` (one per hand,
object, seed and generation parameters, with its progress counters), ``grasps``
(object_T_hand, joint values, contacts, metrics and generation parameters, JSON text;
UNIQUE per build and hypothesis) and ``pairs`` (per left and right grasp of a bimanual
pair, whether the two hands collide, so a second plan on the object reuses it). A batch's
grasps and the build's counters are written in one transaction, so a build killed at any
moment leaves a valid database, and rerunning the same command continues from the last
committed hypothesis: no duplicate, no lost grasp.

A database that is read-only (the file or its folder not writable, or without write bits:
root too leaves such a file alone) is opened read-only and nothing is created beside it:
its grasps are read, a build that is complete needs no write, and the plan's caches (pair
collisions, transfer qualities) are computed and not stored. A write it would need is
refused in one line.
"""

from __future__ import annotations

import json
import os
import sqlite3
from contextlib import closing, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

from bimanual.errors import BimanualError

SCHEMA_VERSION = 6
"""6: a robot hand's Q_D1 measures each joint from the middle of its range (the
characterisation paper's a_i; from the hand's open preshape before). 5: the MyoHand's Q_C3 is 1 / the largest total normal force its muscles apply while they
hold the object (León et al. eq. 9 as written; 1 / the least one before). 4: the metrics
defined on point contacts (the characterisation paper's Q_A1..Q_D2) take one contact per
touching link, its patch's resultant, stored as ``point_contacts``; a
grasp's ``contacts`` are still its links' patch samples, which force closure, Q_C3 (soft
fingers), epsilon_F_N / epsilon_U_N and the realizable forces use; Q_B1 divides by the
bounding box's corner distance, the rho of Q_C1 and Q_C2 (robot hands; the MyoHand's
measures keep the radius). 3: a contact's force
limit is what the joints allow it alone, its whole friction cone within every joint and
motor limit (a patch's samples no longer share it), and its actuator the group of contacts
that share joints or motors (bimanual.grasp.realizable); epsilon_F_N over patches. 2: force
limits bound the normal force, passive (palm, unloaded) contacts carry none, Q_D2 in the
object frame, approach rays along the surface normal, Q_B2/Q_B3 on the fingers' distal
contacts, Q_C3 stored. A database of another version is refused, never read."""

# the sensitivity studies of reference grasps: optional, a database from before them has none
VARIANTS_TABLE = """CREATE TABLE IF NOT EXISTS variants (
    reference INTEGER NOT NULL REFERENCES grasps(id), parameters TEXT NOT NULL, study TEXT NOT NULL,
    PRIMARY KEY (reference, parameters))"""

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS objects (
    name TEXT PRIMARY KEY, mass REAL NOT NULL, center_of_mass TEXT NOT NULL, friction REAL NOT NULL,
    torque_scale REAL NOT NULL, mesh_sha256 TEXT NOT NULL, source TEXT);
CREATE TABLE IF NOT EXISTS hands (
    name TEXT PRIMARY KEY, robot TEXT NOT NULL, urdf TEXT NOT NULL, urdf_sha256 TEXT NOT NULL, spec TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS builds (
    id INTEGER PRIMARY KEY, hand TEXT NOT NULL REFERENCES hands(name), object TEXT NOT NULL REFERENCES objects(name),
    seed INTEGER NOT NULL, parameters TEXT NOT NULL, hypotheses_total INTEGER NOT NULL,
    hypotheses_done INTEGER NOT NULL DEFAULT 0, grasps INTEGER NOT NULL DEFAULT 0,
    force_closure INTEGER NOT NULL DEFAULT 0, seconds REAL NOT NULL DEFAULT 0,
    UNIQUE (hand, object, seed, parameters));
CREATE TABLE IF NOT EXISTS grasps (
    id INTEGER PRIMARY KEY, build INTEGER NOT NULL REFERENCES builds(id), hypothesis INTEGER NOT NULL,
    hand TEXT NOT NULL, object TEXT NOT NULL, object_T_hand TEXT NOT NULL, joints TEXT NOT NULL,
    contacts TEXT NOT NULL, point_contacts TEXT NOT NULL, force_closure INTEGER NOT NULL, metrics TEXT NOT NULL,
    parameters TEXT NOT NULL, UNIQUE (build, hypothesis));
CREATE INDEX IF NOT EXISTS grasps_by_pair ON grasps (hand, object);
CREATE TABLE IF NOT EXISTS transfer (
    grasp INTEGER NOT NULL REFERENCES grasps(id), second_hand TEXT NOT NULL, parameters TEXT NOT NULL,
    tq_mq REAL NOT NULL, tq_gq REAL, tq_sa REAL NOT NULL, tq_np REAL NOT NULL, q_p REAL NOT NULL, q_g REAL NOT NULL,
    q_i REAL NOT NULL, PRIMARY KEY (grasp, second_hand, parameters));
CREATE TABLE IF NOT EXISTS pairs (
    left_grasp INTEGER NOT NULL REFERENCES grasps(id), right_grasp INTEGER NOT NULL REFERENCES grasps(id),
    hands_collide INTEGER NOT NULL, PRIMARY KEY (left_grasp, right_grasp));
"""


@dataclass(frozen=True)
class StoredGrasp:
    """A grasp as the database keeps it: ``object_T_hand`` (4x4 list: the hand's root frame in
    the object frame, m), the hand's ``joints`` ({name: rad, or m if prismatic}), its
    ``contacts`` in the object frame (each {position (m), normal (unit, inward), link, finger,
    actuator, force_limit (N: the realizable normal force; edge_limits per cone edge where
    stored), passive}), its ``id``, the ``hand`` and ``object`` names, whether it is in
    ``force_closure``, its ``metrics`` ({name: value}), the generation ``parameters`` and the
    ``hypothesis`` it came from."""

    object_T_hand: list
    joints: dict
    contacts: list
    point_contacts: list = field(default_factory=list)
    id: int = 0
    hand: str = ""
    object: str = ""
    force_closure: bool = True
    metrics: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    hypothesis: int | None = None

    @classmethod
    def from_row(cls, row: dict, grasp_id: int = 0) -> StoredGrasp:
        """The stored grasp of a database row (:func:`grasp_row`'s, JSON text decoded)."""
        return cls(object_T_hand=json.loads(row["object_T_hand"]), joints=json.loads(row["joints"]),
                   contacts=json.loads(row["contacts"]), point_contacts=json.loads(row["point_contacts"]),
                   id=grasp_id, hand=row["hand"], object=row["object"],
                   force_closure=bool(row["force_closure"]), metrics=json.loads(row["metrics"]),
                   parameters=json.loads(row["parameters"]), hypothesis=row["hypothesis"])


class DatabaseError(BimanualError):
    """The file is not a grasp database of this version, or it does not match the hand/object."""


TABLES = ("meta", "objects", "hands", "builds", "grasps", "transfer", "pairs")


def _identify(path: Path, connection, tables: set[str]) -> None:
    """Refuse a database (its ``tables``, read through ``connection``) that is not a grasp
    database of this version."""
    row = connection.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone() \
        if "meta" in tables else None
    problem = None
    if row is None:
        problem = f"not a grasp database (it holds the tables {', '.join(sorted(tables))} and no schema version)"
    elif not str(row[0]).isdigit():
        problem = f"not a grasp database (its schema version is {row[0]!r}, not a number)"
    elif int(row[0]) != SCHEMA_VERSION:
        problem = (f"a grasp database of schema version {row[0]}, this bimanual reads version {SCHEMA_VERSION} "
                   "(its grasps are computed differently); rebuild it with `bimanual grasps build` into a new file")
    elif not set(TABLES) <= tables:
        problem = f"a damaged grasp database (it lacks the tables {', '.join(sorted(set(TABLES) - tables))})"
    if problem:
        raise DatabaseError(f"{path}: {problem}")


def writable(path: Path) -> bool:
    """Whether this process may write ``path`` (a file or folder): the OS allows it and the
    path has a write bit (the OS lets root write anything; a file its owner made read-only is
    read-only here too)."""
    return os.access(path, os.W_OK) and bool(path.stat().st_mode & 0o222)


def _read_only_uri(path: Path) -> str:
    """SQLite's read-only URI of ``path``: immutable (nothing created beside it) unless a
    write-ahead log of it exists, which has to be read too."""
    flags = "mode=ro" if Path(f"{path}-wal").exists() else "mode=ro&immutable=1"
    return f"file:{quote(str(path.resolve()))}?{flags}"


class GraspDatabase:
    """A grasp database file. ``create``: a new file (or an empty database) is initialised;
    otherwise the file must exist. Any other file is identified before anything is written:
    a SQLite file that is not a grasp database of this version is refused, left as it was."""

    def __init__(self, path: str | Path, create: bool = True):
        self.path = Path(path)
        if self.path.is_dir():
            raise DatabaseError(f"{self.path}: a folder, not a grasp database file")
        if not self.path.exists():
            if not create:
                raise DatabaseError(f"{self.path}: no such grasp database")
            if not self.path.parent.is_dir():
                raise DatabaseError(f"{self.path}: the folder {self.path.parent} does not exist")
        try:
            tables = set()
            if self.path.exists() and self.path.stat().st_size > 0:    # identified read-only first
                with closing(sqlite3.connect(_read_only_uri(self.path), uri=True, timeout=30.0)) as probe:
                    tables = {name for (name,) in probe.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
                    if tables:
                        _identify(self.path, probe, tables)
            exists = self.path.exists()
            self.read_only = not writable(self.path.parent) or (exists and not writable(self.path))
            if self.read_only:
                if not exists or not tables:
                    raise DatabaseError(f"{self.path}: cannot create a grasp database there (the "
                                        f"{'file' if exists else 'folder'} is read-only)")
                self.connection = sqlite3.connect(_read_only_uri(self.path), uri=True, timeout=30.0)
                return
            self.connection = sqlite3.connect(str(self.path), timeout=30.0)
            self.connection.execute("PRAGMA journal_mode=WAL")
            # a commit reaches the write-ahead log without waiting for the disk: it survives a
            # killed process (the log is replayed on the next open), only a power cut may undo
            # the last commits, never leaving the file inconsistent
            self.connection.execute("PRAGMA synchronous=NORMAL")
            self.connection.execute("PRAGMA foreign_keys=ON")
            if not tables:                                 # a new file or an empty database
                with self.connection:
                    self.connection.executescript(SCHEMA)
                    self.connection.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
        except sqlite3.DatabaseError as error:
            if hasattr(self, "connection"):
                self.connection.close()
            raise DatabaseError(f"{self.path}: not a grasp database ({error})") from None

    def close(self) -> None:
        self.connection.close()

    def __enter__(self) -> "GraspDatabase":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def transaction(self):
        """One transaction: committed whole, or (a full disk, a file turned read-only) rolled back
        and refused in one line, the database as it was before it."""
        if self.read_only:
            raise DatabaseError(f"{self.path}: read-only (the file or its folder is not writable), and this "
                                "needs to write to it (new grasps); make it writable or use another database")
        try:
            with self.connection:
                yield self.connection
        except sqlite3.OperationalError as error:
            raise DatabaseError(f"{self.path}: cannot write ({error}); is the disk full or the file read-only?") from None

    # -- identities --------------------------------------------------------------------
    def register_object(self, name: str, mass: float, center_of_mass, friction: float, torque_scale: float,
                        mesh_sha256: str, source: str = "") -> None:
        """Record an object, or check that the recorded one is the same (mass, mesh)."""
        row = self.connection.execute("SELECT mass, mesh_sha256, friction FROM objects WHERE name = ?", (name,)).fetchone()
        if row is None:
            with self.transaction() as db:
                db.execute("INSERT INTO objects VALUES (?, ?, ?, ?, ?, ?, ?)",
                           (name, mass, json.dumps(list(map(float, center_of_mass))), friction, torque_scale,
                            mesh_sha256, source))
        elif row[1] != mesh_sha256 or abs(row[0] - mass) > 1e-9 or abs(row[2] - friction) > 1e-9:
            raise DatabaseError(f"{self.path}: object {name!r} is recorded with another mesh, mass or friction; "
                                "use another database or another object name")

    def register_hand(self, name: str, robot: str, urdf: str, urdf_sha256: str, spec: dict) -> None:
        """Record a hand, or check that the recorded one has the same URDF."""
        row = self.connection.execute("SELECT urdf_sha256, spec FROM hands WHERE name = ?", (name,)).fetchone()
        if row is None:
            with self.transaction() as db:
                db.execute("INSERT INTO hands VALUES (?, ?, ?, ?, ?)", (name, robot, urdf, urdf_sha256, json.dumps(spec)))
        elif row[0] != urdf_sha256:
            raise DatabaseError(f"{self.path}: hand {name!r} was recorded from another URDF; use another database")
        elif json.loads(row[1]).get("torque_limits", spec.get("torque_limits")) != spec.get("torque_limits"):
            raise DatabaseError(f"{self.path}: hand {name!r} was recorded with other torque or motor limits; use another "
                                "database or another hand name")

    # -- builds ------------------------------------------------------------------------
    def build(self, hand: str, object_name: str, seed: int, parameters: dict, hypotheses_total: int) -> dict:
        """The build row of this hand, object, seed and parameters (created if new)."""
        key = json.dumps(parameters, sort_keys=True)

        def recorded():
            return self.connection.execute(
                "SELECT id, hypotheses_done, grasps, force_closure, seconds, hypotheses_total FROM builds "
                "WHERE hand = ? AND object = ? AND seed = ? AND parameters = ?",
                (hand, object_name, seed, key)).fetchone()

        row = recorded()
        if row is None:                                    # written only when new
            with self.transaction() as db:
                db.execute("INSERT OR IGNORE INTO builds (hand, object, seed, parameters, hypotheses_total) "
                           "VALUES (?, ?, ?, ?, ?)", (hand, object_name, seed, key, hypotheses_total))
            row = recorded()
        if row[5] != hypotheses_total:
            raise DatabaseError(f"{self.path}: the recorded build enumerated {row[5]} hypotheses, now "
                                f"{hypotheses_total}: the object or hand changed; use another database")
        return dict(zip(("id", "hypotheses_done", "grasps", "force_closure", "seconds", "hypotheses_total"), row))

    def commit_batch(self, build_id: int, first: int, count: int, rows: list[dict], grasps: int, seconds: float) -> None:
        """Store a batch of hypotheses [first, first + count): its force-closure grasps and the
        build's counters, in one transaction. A batch already committed is refused."""
        with self.transaction() as db:
            done = db.execute("SELECT hypotheses_done FROM builds WHERE id = ?", (build_id,)).fetchone()[0]
            if done != first:
                raise DatabaseError(f"{self.path}: another build is writing this database (it is at hypothesis "
                                    f"{done}, this one at {first}); let it finish, then run this command again")
            db.executemany(
                "INSERT INTO grasps (build, hypothesis, hand, object, object_T_hand, joints, contacts, point_contacts, "
                "force_closure, metrics, parameters) VALUES (:build, :hypothesis, :hand, :object, :object_T_hand, "
                ":joints, :contacts, :point_contacts, :force_closure, :metrics, :parameters)",
                [{**row, "build": build_id} for row in rows])
            db.execute("UPDATE builds SET hypotheses_done = hypotheses_done + ?, grasps = grasps + ?, "
                       "force_closure = force_closure + ?, seconds = seconds + ? WHERE id = ?",
                       (count, grasps, len(rows), seconds, build_id))

    # -- reading -----------------------------------------------------------------------
    def grasps(self, hand: str | None = None, object_name: str | None = None) -> list[StoredGrasp]:
        """Stored grasps, optionally of one hand and object, by id."""
        columns = ("id", "hand", "object", "object_T_hand", "joints", "contacts", "point_contacts", "force_closure",
                   "metrics", "parameters", "hypothesis")
        query, arguments = f"SELECT {', '.join(columns)} FROM grasps", []
        conditions = []
        if hand is not None:
            conditions.append("hand = ?")
            arguments.append(hand)
        if object_name is not None:
            conditions.append("object = ?")
            arguments.append(object_name)
        if conditions:
            query += " WHERE " + " AND ".join(conditions)
        rows = self.connection.execute(query + " ORDER BY id", arguments).fetchall()
        return [StoredGrasp.from_row(dict(zip(columns, r)), r[0]) for r in rows]

    def pair_collisions(self, left_ids, right_ids) -> np.ndarray | None:
        """(len(left_ids), len(right_ids)) bool of stored bimanual pairs (True: the hands
        collide), or None when any of these pairs is not stored yet."""
        left_ids, right_ids = [int(i) for i in left_ids], [int(i) for i in right_ids]
        row_of, column_of = {g: k for k, g in enumerate(left_ids)}, {g: k for k, g in enumerate(right_ids)}
        result = np.zeros((len(left_ids), len(right_ids)), dtype=bool)
        found = 0
        for chunk, marks in _id_chunks(left_ids):
            rows = self.connection.execute(
                f"SELECT left_grasp, right_grasp, hands_collide FROM pairs WHERE left_grasp IN ({marks})", chunk)
            for left, right, collide in rows:
                if right in column_of:
                    result[row_of[left], column_of[right]] = bool(collide)
                    found += 1
        return result if found == result.size else None

    def store_pair_collisions(self, left_ids, right_ids, collide: np.ndarray) -> None:
        """Record the hand-hand collision of every left x right pair (one transaction; a cache,
        not stored in a read-only database)."""
        if self.read_only:
            return
        with self.transaction() as db:
            db.executemany("INSERT OR REPLACE INTO pairs VALUES (?, ?, ?)",
                           [(int(a), int(b), int(collide[i, j])) for i, a in enumerate(left_ids)
                            for j, b in enumerate(right_ids)])

    TRANSFER_COLUMNS = ("TQ_MQ", "TQ_GQ", "TQ_SA", "TQ_NP", "Q_p", "Q_g", "Q_i")

    def transfer_qualities(self, grasp_ids, second_hand: str | None = None, parameters: dict | None = None) -> dict:
        """{grasp id: {TQ_MQ, TQ_GQ (None: infinite), TQ_SA, TQ_NP, Q_p, Q_g, Q_i}} of the stored
        transfer qualities (for this second hand and parameters; else the latest of each grasp)."""
        found = {}
        for chunk, marks in _id_chunks(grasp_ids):
            query = f"SELECT grasp, tq_mq, tq_gq, tq_sa, tq_np, q_p, q_g, q_i FROM transfer WHERE grasp IN ({marks})"
            arguments = list(chunk)
            if second_hand is not None:
                query += " AND second_hand = ? AND parameters = ?"
                arguments += [second_hand, json.dumps(parameters, sort_keys=True)]
            for row in self.connection.execute(query + " ORDER BY rowid", arguments):
                found[row[0]] = dict(zip(self.TRANSFER_COLUMNS, row[1:]))
        return found

    def store_transfer_qualities(self, second_hand: str, parameters: dict, values: dict) -> None:
        """Record {grasp id: {TQ_MQ, ...}} (one transaction; a grasp computed again is replaced;
        a cache, not stored in a read-only database)."""
        if self.read_only:
            return
        key = json.dumps(parameters, sort_keys=True)
        with self.transaction() as db:
            db.executemany("INSERT OR REPLACE INTO transfer VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                           [(int(grasp), second_hand, key, *(v[c] for c in self.TRANSFER_COLUMNS))
                            for grasp, v in values.items()])

    def variants(self, reference_ids, parameters: dict) -> dict:
        """{grasp id: its stored sensitivity study (bimanual.synthesis.sensitivity.study_references),
        None where its reference did not close in force closure} for these perturbation
        ``parameters``; the references not studied yet are left out."""
        if not self.connection.execute("SELECT 1 FROM sqlite_master WHERE name = 'variants'").fetchone():
            return {}                                # a database from before studies were stored
        key, found = json.dumps(parameters, sort_keys=True), {}
        for chunk, marks in _id_chunks(reference_ids):
            rows = self.connection.execute(f"SELECT reference, study FROM variants WHERE parameters = ? AND reference "
                                           f"IN ({marks})", [key, *chunk])
            found.update((reference, json.loads(study)) for reference, study in rows)
        return found

    def store_variants(self, reference_id: int, parameters: dict, study: dict | None) -> None:
        """Record one reference's sensitivity study (one transaction; studied again: replaced)."""
        with self.transaction() as db:
            db.execute(VARIANTS_TABLE)
            db.execute("INSERT OR REPLACE INTO variants VALUES (?, ?, ?)",
                       (int(reference_id), json.dumps(parameters, sort_keys=True), json.dumps(study)))

    def object_row(self, name: str) -> dict | None:
        row = self.connection.execute("SELECT name, mass, center_of_mass, friction, torque_scale FROM objects "
                                      "WHERE name = ?", (name,)).fetchone()
        if row is None:
            return None
        return {"name": row[0], "mass": row[1], "center_of_mass": json.loads(row[2]), "friction": row[3],
                "torque_scale": row[4]}

    def pairs(self) -> list[tuple[str, str, int]]:
        return self.connection.execute("SELECT hand, object, COUNT(*) FROM grasps GROUP BY hand, object").fetchall()


def _id_chunks(ids, size: int = 500):
    """The ids (ints) in chunks of at most ``size`` (SQLite's limit on bound variables), each
    with its "?,?,..." placeholders."""
    ids = [int(i) for i in ids]
    for start in range(0, len(ids), size):
        chunk = ids[start:start + size]
        yield chunk, ",".join("?" * len(chunk))


def point_contact_records(contacts) -> list[dict]:
    """The stored form of point contacts (one per touching link: position m, inward unit
    normal, link, finger; object frame)."""
    return [{"position": [float(v) for v in c.position], "normal": [float(v) for v in c.normal], "link": c.link,
             "finger": c.finger} for c in contacts]


def grasp_row(grasp, hand_name: str, object_name: str) -> dict:
    """The database row of a Grasp (see bimanual.synthesis.grasps)."""
    hypothesis = grasp.hypothesis
    edges = grasp.edge_limits if grasp.edge_limits is not None else [None] * len(grasp.contacts)
    contacts = [{"position": [float(v) for v in c.position], "normal": [float(v) for v in c.normal], "link": c.link,
                 "finger": c.finger, "actuator": int(a), "force_limit": float(f), "passive": bool(p),
                 **({} if e is None or p else {"edge_limits": [float(v) for v in e]})}
                for c, a, f, p, e in zip(grasp.contacts, grasp.actuators, grasp.force_limits, grasp.passive, edges)]
    return {"hypothesis": hypothesis.index, "hand": hand_name, "object": object_name,
            "object_T_hand": json.dumps(np.asarray(grasp.object_T_hand).tolist()),
            "joints": json.dumps({k: float(v) for k, v in grasp.joints.items()}),
            "contacts": json.dumps(contacts), "point_contacts": json.dumps(point_contact_records(grasp.point_contacts)),
            "force_closure": int(grasp.force_closure),
            "metrics": json.dumps({k: float(v) for k, v in grasp.metrics.items()}),
            "parameters": json.dumps({"ray": hypothesis.ray, "alpha": hypothesis.alpha, "standoff": hypothesis.standoff,
                                      "roll": hypothesis.roll, "preshape": hypothesis.preshape})}
