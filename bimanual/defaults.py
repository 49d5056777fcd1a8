"""The build defaults, in one place (plain numbers: the CLI reads them without numpy)."""

MAP_VOXEL = 0.05
"""Voxel side of a reachability map, m (Sundaram et al.: 5 cm)."""
MAP_DIRECTIONS = 200
"""Approach directions per voxel."""
MAP_ROLLS = 50
"""Roll bins per direction."""
MAP_SAMPLES = 2_000_000_000
"""Sample budget of a map build (it stops earlier when converged)."""
MAP_BATCH_SIZE = 1_000_000
"""Configurations per batch of a map build."""
MAP_PLAIN_BATCHES = 200
"""Batches of plain samples before the orbits of the first joint start."""
GRASP_BATCH = 16
"""Hypotheses per batch of a grasp build (one database transaction each)."""
