"""Pictures of maps: slices of the capability map (reachability index per voxel), like
Sundaram et al. Fig. 9, and front/side views of a fused map (Figs. 10-11)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_capability_slices(reachability, output: str | Path, slices: int = 6, title: str = "") -> None:
    """Horizontal slices (x-y, at evenly spaced heights) of the reachability index."""
    from bimanual.viz import pyplot

    plt = pyplot()
    grid = reachability.grid
    index = reachability.reachability_index().reshape(grid.shape)
    occupied = np.flatnonzero(index.any(axis=(0, 1)))
    if len(occupied) == 0:
        occupied = np.arange(grid.shape[2])
    levels = np.unique(np.linspace(occupied[0], occupied[-1], min(slices, len(occupied))).round().astype(int))
    columns = min(3, len(levels))
    rows = -(-len(levels) // columns)
    figure, axes = plt.subplots(rows, columns, figsize=(4 * columns, 3.6 * rows), squeeze=False)
    extent = [grid.lower[0], grid.upper[0], grid.lower[1], grid.upper[1]]
    for axis, level in zip(axes.ravel(), levels):
        image = axis.imshow(index[:, :, level].T, origin="lower", extent=extent, vmin=0, vmax=max(index.max(), 1e-9),
                            cmap="viridis")
        axis.set_title(f"z = {grid.lower[2] + (level + 0.5) * grid.voxel:.2f} m")
        axis.set_xlabel("x (m)")
        axis.set_ylabel("y (m)")
    for axis in axes.ravel()[len(levels):]:
        axis.axis("off")
    figure.colorbar(image, ax=axes.ravel().tolist(), label="reachability index")
    figure.suptitle(title or f"capability map: {reachability.identity.robot} {reachability.identity.arm}")
    figure.savefig(output, dpi=110)
    plt.close(figure)


def plot_fused_views(grid, occupied: np.ndarray, maps: list, output: str | Path, title: str = "") -> None:
    """Front (x-z) and side (y-z) projections of a fused map's voxels over the arms' maps."""
    from bimanual.viz import pyplot

    plt = pyplot()
    figure, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    fused = grid.center_of(np.flatnonzero(occupied))
    for axis, (a, b, name) in zip(axes, [(0, 2, "front (x-z)"), (1, 2, "side (y-z)")]):
        for reachability, color in zip(maps, ("tab:blue", "tab:orange")):
            centers = reachability.grid.center_of(np.flatnonzero(reachability.reachability_index() > 0))
            axis.scatter(centers[:, a], centers[:, b], s=4, alpha=0.05, color=color)
        axis.scatter(fused[:, a], fused[:, b], s=8, color="tab:red", label="fused")
        axis.set_title(name)
        axis.set_xlabel("xyz"[a] + " (m)")
        axis.set_ylabel("z (m)")
        axis.set_aspect("equal")
    axes[0].legend(loc="upper right")
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(output, dpi=110)
    plt.close(figure)
