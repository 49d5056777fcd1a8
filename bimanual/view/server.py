"""The viser side of ``bimanual view``: scene nodes, the side panel, and one rendered view
without a person (``--screenshot``, through a headless Chromium that the server asks for a
render).

Node names are the parts' names under ``/plan``, ``/map`` and ``/grasps``: ``robot/...``,
``table``, ``object``, ``hands/<role>/<k>``, ``contacts/<role>/<k>``, ``task_wrench``,
``voxels``, ``fused``.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from bimanual.errors import InvalidInputError
from bimanual.view.scene import Part

VOXEL_COLOURMAP = "viridis"


class Viewer:
    """A viser server and the names of the nodes it shows (for tests and reports)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8080):
        import viser

        logging.getLogger("websockets").setLevel(logging.CRITICAL)
        with contextlib.redirect_stdout(io.StringIO()):          # viser's banner: we print our own line
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self.nodes: dict[str, object] = {}
        self.controls: dict[str, object] = {}      # the panel's inputs by label (tests set their values)
        self.url = f"http://{host}:{self.server.get_port()}"      # viser moves on when the port is taken

    def show(self, parts: list[Part], prefix: str) -> None:
        for part in parts:
            self.nodes[f"{prefix}/{part.name}"] = self.server.scene.add_mesh_simple(
                f"{prefix}/{part.name}", part.vertices.astype(np.float32), part.faces.astype(np.uint32),
                color=part.colour, opacity=part.opacity if part.opacity < 1 else None)

    def control(self, handle):
        """Keep a panel input under its label; returns it."""
        self.controls[handle.label] = handle
        return handle

    def remove(self, prefix: str) -> None:
        for name in [n for n in self.nodes if n.startswith(prefix)]:
            self.nodes.pop(name).remove()

    def points(self, name: str, points: np.ndarray, colours: np.ndarray, size: float) -> None:
        if name in self.nodes:
            self.nodes.pop(name).remove()
        self.nodes[name] = self.server.scene.add_point_cloud(name, points.astype(np.float32),
                                                             colours.astype(np.uint8), point_size=size,
                                                             point_shape="square")

    def look(self, position, target) -> None:
        """Where new clients' cameras start, and every connected client's camera now."""
        self.server.initial_camera.position = tuple(map(float, position))
        self.server.initial_camera.look_at = tuple(map(float, target))
        for client in self.server.get_clients().values():
            client.camera.position = tuple(map(float, position))
            client.camera.look_at = tuple(map(float, target))

    def screenshot(self, path: str | Path, width: int = 1280, height: int = 800, timeout: float = 60.0) -> np.ndarray:
        """Render the scene once in a headless Chromium (Debian's ``chromium``) connected to
        this server and write it as a PNG; returns the image (height, width, 3) uint8."""
        import imageio.v3 as iio

        browser = shutil.which("chromium") or shutil.which("chromium-browser")
        if browser is None:
            raise InvalidInputError("a screenshot needs a Chromium browser: apt-get install chromium", ("screenshot",))
        before = set(self.server.get_clients())
        with tempfile.TemporaryDirectory() as profile:
            process = subprocess.Popen(
                [browser, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", f"--user-data-dir={profile}", f"--window-size={width},{height}",
                 self.url], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                env={**os.environ, "TMPDIR": profile})          # its singleton socket folder goes with the profile
            try:
                client = self._new_client(before, timeout)
                client.camera.position = self.server.initial_camera.position
                client.camera.look_at = self.server.initial_camera.look_at
                image = self._settled_render(client, width, height)
            finally:
                _end(process)
        iio.imwrite(str(path), image)
        return image

    @staticmethod
    def _settled_render(client, width: int, height: int, settle: float = 15.0) -> np.ndarray:
        """A render once the scene's messages have reached the page: the first render that is
        not a near-blank background, rendering again every half second (a loaded machine takes
        longer than the usual second), or the last one after ``settle`` seconds."""
        deadline = time.monotonic() + settle
        time.sleep(1.0)
        while True:
            image = client.get_render(height=height, width=width)
            if image.std() > 10 or time.monotonic() > deadline:
                return image
            time.sleep(0.5)

    def _new_client(self, before: set, timeout: float):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            clients = self.server.get_clients()
            fresh = [clients[k] for k in clients if k not in before]
            if fresh:
                return fresh[0]
            time.sleep(0.1)
        raise InvalidInputError(f"the headless browser did not open {self.url} within {timeout:.0f} s")

    def stop(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()


def _end(process: subprocess.Popen) -> None:
    """End a browser and every process it started (its own session)."""
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=10)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def _bounds(parts: list[Part]) -> tuple[np.ndarray, np.ndarray]:
    points = np.vstack([p.vertices for p in parts])
    return points.min(axis=0), points.max(axis=0)


def _frame(viewer: Viewer, lower: np.ndarray, upper: np.ndarray, target=None) -> None:
    """Put the camera in front of and above the box [lower, upper], looking at ``target``
    (default its centre)."""
    centre = (lower + upper) / 2 if target is None else np.asarray(target, dtype=float)
    size = float(np.max(upper - lower))
    viewer.look(centre + size * np.array([0.75, 0.5, 0.45]), centre)


# -- plans ------------------------------------------------------------------------------
def show_plan(viewer: Viewer, document: dict, db: str | None) -> None:
    """The plan's scene and a panel of its ranked pairs; choosing a pair shows its two grasps
    (from the database, hands at the object, the robot kept at the plan's joints) and its
    Q-alpha, R^v, U^Q and IK result."""
    from bimanual.view.scene import plan_parts

    parts = plan_parts(document)
    viewer.show(parts, "/plan")
    world_T_object = np.asarray(document.get("world_T_object_handover") or document["world_T_object"], dtype=float)
    lower, upper = _bounds([p for p in parts if not p.name.startswith("table")])
    _frame(viewer, lower, upper, world_T_object[:3, 3])
    gui = viewer.server.gui
    gui.add_markdown(f"**{document['setup']}**, {document['object']}")
    ranked = document.get("ranked") or []
    if not ranked:
        return
    labels = [f"{k + 1}. left {r['left']} / right {r['right']}" for k, r in enumerate(ranked)]
    chosen = viewer.control(gui.add_dropdown("ranked pair", labels, initial_value=labels[0]))
    details = gui.add_markdown(_pair_text(ranked[0]))
    stored: dict = {}                         # {arm: {grasp id: grasp}}, read once, at the first choice

    @chosen.on_update
    def _(_event) -> None:
        pair = ranked[labels.index(chosen.value)]
        details.content = _pair_text(pair)
        if db is not None:
            if not stored:
                stored.update(_plan_grasps(document, db))
            _show_pair_grasps(viewer, document, stored, pair, world_T_object)


def _pair_text(pair: dict) -> str:
    return (f"Q-alpha **{pair['q_alpha']:.2f} N** (left {pair['q_alpha_left']:.2f}, right {pair['q_alpha_right']:.2f})  \n"
            f"R^v **{pair['r_v']:.4f} m³** (index left {pair['index_left']:.2f}, right {pair['index_right']:.2f})  \n"
            f"U^Q **{pair['u_q']:.3f}**  \nIK: {pair.get('ik') or 'not tried'}")


def _plan_grasps(document: dict, db: str) -> dict:
    """{arm: {grasp id: stored grasp}} of the plan's hands on its object."""
    from bimanual.db import GraspDatabase
    from bimanual.geometry.objects import resolve_object

    name = resolve_object(document.get("object_spec", document["object"])).name
    with GraspDatabase(db, create=False) as database:
        return {arm: {g.id: g for g in database.grasps(document["plan"][arm]["hand"], name)}
                for arm in ("left", "right")}


def _show_pair_grasps(viewer: Viewer, document: dict, stored: dict, pair: dict, world_T_object: np.ndarray) -> None:
    from bimanual.geometry.objects import resolve_object
    from bimanual.kinematics.hands import hand_model
    from bimanual.view.scene import cone_parts, hand_parts

    target = resolve_object(document.get("object_spec", document["object"]))
    viewer.remove("/plan/hands")
    viewer.remove("/plan/contacts")
    parts = []
    for arm, colour in (("left", (60, 180, 75)), ("right", (245, 130, 48))):
        grasp = stored[arm].get(pair[arm])
        if grasp is None:
            continue                                      # another database than the plan's
        hand = hand_model(document["plan"][arm]["hand"])
        parts += hand_parts(hand, world_T_object @ np.asarray(grasp.object_T_hand), grasp.joints,
                            f"hands/{arm}", colour)
        parts += cone_parts(grasp.contacts, world_T_object, target.friction, f"contacts/{arm}", colour)
    viewer.show(parts, "/plan")


# -- maps -------------------------------------------------------------------------------
def show_map(viewer: Viewer, path: str, fused_with: str | None = None, world_T_hands=None) -> None:
    """A capability map as voxels coloured by reachability index (the scale in the panel),
    three sliders that keep the voxels below a cut along x, y and z (y starts halfway), and
    the fused map R^v of two grasps over it."""
    from matplotlib import colormaps

    from bimanual.reachability.maps import ReachabilityMap

    reach = ReachabilityMap.load(path)
    index = reach.voxel_index()
    reached = np.flatnonzero(index > 0)
    if not len(reached):
        raise InvalidInputError(f"{path}: the map reaches no voxel")
    centres = reach.grid.center_of(reached)
    colours = (np.asarray(colormaps[VOXEL_COLOURMAP](index[reached]))[:, :3] * 255).astype(np.uint8)
    size = float(reach.grid.voxel)
    gui = viewer.server.gui
    gui.add_markdown(f"**{reach.identity.robot} {reach.identity.arm}**: {len(reached)} voxels reached, "
                     f"{size * 100:.0f} cm  \nreachability index: {_colour_scale()}")
    lower, upper = centres.min(axis=0), centres.max(axis=0)
    # the cut starts through the middle along y: the cross-section shows the index inside
    # (the outer shell is reached by few orientations and would hide it)
    start = [upper[0], (lower[1] + upper[1]) / 2, upper[2]]
    cuts = [viewer.control(gui.add_slider(f"cut {axis} (m)", float(lower[k]), float(upper[k]), size, float(start[k])))
            for k, axis in enumerate("xyz")]

    def redraw(_event=None) -> None:
        keep = np.all(centres <= np.array([c.value for c in cuts]) + 1e-9, axis=1)
        viewer.points("/map/voxels", centres[keep], colours[keep], size * 0.9)

    for cut in cuts:
        cut.on_update(redraw)
    redraw()
    if fused_with is not None:
        from bimanual.reachability.fusion import FusionMaps

        other = ReachabilityMap.load(fused_with)
        fused = FusionMaps(reach, other).constrained(*world_T_hands)
        cells = reach.grid.center_of(np.flatnonzero(fused.occupied))
        gui.add_markdown(f"fused with {Path(fused_with).name}: R^v = {fused.volume:.4f} m³ ({fused.voxels} voxels, red)")
        if len(cells):
            viewer.points("/map/fused", cells, np.tile([230, 30, 30], (len(cells), 1)), size * 1.0)
    _frame(viewer, lower, upper)


def _colour_scale() -> str:
    from matplotlib import colormaps

    stops = []
    for value in (0.0, 0.25, 0.5, 0.75, 1.0):
        r, g, b, _ = (int(255 * c) for c in colormaps[VOXEL_COLOURMAP](value))
        stops.append(f"<span style='color:#{r:02x}{g:02x}{b:02x}'>■</span> {value:.2f}")
    return " ".join(stops)


# -- grasp databases --------------------------------------------------------------------
def show_database(viewer: Viewer, db: str, hand_name: str, object_spec) -> None:
    """The grasps of a hand on an object (a catalogue name or an object spec of
    bimanual.synthesis.build.resolve_object), one at a time (a slider), with their metrics
    and, where computed, their four transfer qualities."""
    from bimanual.db import GraspDatabase
    from bimanual.geometry.objects import resolve_object
    from bimanual.human.build import HUMAN_HAND
    from bimanual.kinematics.hands import hand_model
    from bimanual.view.scene import cone_parts, hand_parts, human_hand_parts, placed

    target = resolve_object(object_spec)
    hand = None if hand_name == HUMAN_HAND else hand_model(hand_name)
    with GraspDatabase(db, create=False) as database:
        grasps = database.grasps(HUMAN_HAND if hand is None else hand.spec.name, target.name)
        transfer = database.transfer_qualities([g.id for g in grasps]) if grasps else {}
    if not grasps:
        raise InvalidInputError(f"{db} holds no grasps of {hand_name} on {target.name}")
    viewer.show([placed(target.mesh, np.eye(4), "object", (90, 140, 220), 0.8)], "/grasps")
    gui = viewer.server.gui
    chooser = viewer.control(gui.add_slider("grasp", 0, len(grasps) - 1, 1, 0))
    details = gui.add_markdown("")

    def redraw(_event=None) -> None:
        grasp = grasps[int(chooser.value)]
        viewer.remove("/grasps/hand")
        viewer.remove("/grasps/contacts")
        object_T_hand = np.asarray(grasp.object_T_hand)
        parts = human_hand_parts(object_T_hand, grasp.joints, "hand", (230, 190, 160)) if hand is None else \
            hand_parts(hand, object_T_hand, grasp.joints, "hand", (60, 180, 75))
        parts += cone_parts(grasp.contacts, np.eye(4), target.friction, "contacts", (245, 130, 48))
        viewer.show(parts, "/grasps")
        metrics = {**grasp.metrics, **{k: v for k, v in transfer.get(grasp.id, {}).items() if k.startswith("TQ")}}
        details.content = f"grasp **{grasp.id}**  \n" + "  \n".join(
            f"{name}: {value:.4g}" if isinstance(value, (int, float)) else f"{name}: {value}"
            for name, value in metrics.items())

    chooser.on_update(redraw)
    redraw()
    lower, upper = target.mesh.bounds
    _frame(viewer, lower - 0.1, upper + 0.1)
