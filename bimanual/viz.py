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
    median marked, like the characterisation paper Fig. 7."""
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


def plot_plan(document: dict, object_mesh, output: str | Path) -> None:
    """A picture like Sundaram et al.'s Fig. 12: Q-alpha, R^v and U^Q of the ranked pairs (the
    plan's pair marked), beside the scene: the table top, the object at world_T_object, the
    contact points of both hands and their TCPs (world frame, metres)."""
    plt = pyplot()
    ranked = document.get("ranked") or []
    figure = plt.figure(figsize=(12, 4.5))
    labels = [f"{r['left']}/{r['right']}" for r in ranked]
    plan = document.get("plan")
    chosen = next((k for k, r in enumerate(ranked) if plan and r["left"] == plan["left"]["grasp"]
                   and r["right"] == plan["right"]["grasp"]), None)
    for column, (key, title) in enumerate((("q_alpha", "Q-alpha (N)"), ("r_v", "R^v (m^3)"), ("u_q", "U^Q"))):
        axis = figure.add_subplot(1, 4, column + 1)
        values = [r[key] for r in ranked]
        colours = ["tab:red" if k == chosen else "tab:blue" for k in range(len(values))]
        axis.bar(range(len(values)), values, color=colours)
        axis.set_xticks(range(len(values)), labels, rotation=90, fontsize=7)
        axis.set_title(title)
        axis.set_xlabel("pair (left/right grasp id)", fontsize=8)
    scene = figure.add_subplot(1, 4, 4, projection="3d")
    world_T_object = np.asarray(document["world_T_object"], dtype=float)
    vertices = _draw_object(scene, object_mesh, world_T_object, "lightgrey")
    if plan:
        for arm, colour in (("left", "tab:green"), ("right", "tab:orange")):
            points = np.array([c["position"] for c in plan[arm]["contacts"]]) @ world_T_object[:3, :3].T \
                + world_T_object[:3, 3]
            tcp = np.asarray(plan[arm]["world_T_tcp"])[:3, 3]
            scene.scatter(*points.T, color=colour, s=12, label=f"{arm} contacts")
            scene.scatter(*tcp, color=colour, marker="^", s=40, label=f"{arm} TCP")
    _draw_table_top(scene, world_T_object[:2, 3], float(vertices[:, 2].min()))
    scene.set_title(f"{document['setup']}, {document['object']}")
    scene.legend(fontsize=6, loc="upper left")
    figure.tight_layout()
    figure.savefig(output, dpi=110)
    plt.close(figure)


def plot_transfer(document: dict, object_mesh, output: str | Path) -> None:
    """The hand-over scene of a transfer plan: the object where it was (grey) and where it is
    passed (blue), the giver's and the receiver's TCPs there, the table top (world frame, m)."""
    plt = pyplot()
    figure = plt.figure(figsize=(6, 5))
    scene = figure.add_subplot(1, 1, 1, projection="3d")
    lowest = np.inf
    for key, colour, label in (("world_T_object", "lightgrey", "object at the start"),
                               ("world_T_object_handover", "tab:blue", "object at the hand-over")):
        if document.get(key) is None:
            continue
        pose = np.asarray(document[key], dtype=float)
        lowest = min(lowest, float(_draw_object(scene, object_mesh, pose, colour)[:, 2].min()))
        scene.scatter(*pose[:3, 3], color=colour, s=10, label=label)
    for role, colour in (("giver", "tab:green"), ("receiver", "tab:orange")):
        if document.get(role):
            tcp = np.asarray(document[role]["world_T_tcp"])
            scene.scatter(*tcp[:3, 3], color=colour, marker="^", s=50, label=f"{role} TCP ({document[role]['arm']})")
            scene.quiver(*tcp[:3, 3], *(0.08 * tcp[:3, 2]), color=colour)
    _draw_table_top(scene, np.asarray(document["world_T_object"], dtype=float)[:2, 3], lowest)
    scene.set_title(f"{document['setup']}, {document['object']}: {document['from']} to {document['to']} hand")
    scene.legend(fontsize=6, loc="upper left")
    figure.tight_layout()
    figure.savefig(output, dpi=110)
    plt.close(figure)


def _draw_object(scene, mesh, world_T_object: np.ndarray, colour: str) -> np.ndarray:
    """Draw the mesh at world_T_object on a 3D axis; returns its world vertices (V, 3), m."""
    vertices = np.asarray(mesh.vertices) @ world_T_object[:3, :3].T + world_T_object[:3, 3]
    scene.plot_trisurf(vertices[:, 0], vertices[:, 1], vertices[:, 2], triangles=np.asarray(mesh.faces),
                       color=colour, alpha=0.5, linewidth=0)
    return vertices


def _draw_table_top(scene, centre_xy: np.ndarray, height: float, half: float = 0.3) -> None:
    """A square outline of the table top around (x, y) at z = height (world frame, m)."""
    corners = np.asarray(centre_xy) + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]])
    scene.plot(corners[:, 0], corners[:, 1], np.full(5, height), color="saddlebrown", label="table top")
