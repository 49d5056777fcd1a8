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
MAP_SKIP_AFTER = 8
"""A self-collision filtered build stops testing a voxel and approach direction with no cell
reached after this many samples there collided (0: never)."""
CONE_EDGES = 8
"""Edges of the linearised friction cones everywhere the project computes wrench spaces (the
grasp database's realizable forces per edge, the planner, the transfer and human measures)."""
GRASP_BATCH = 16
"""Hypotheses per batch of a grasp build (one database transaction each)."""
SPECIFIC_TENSION = 35.0e4
"""N/m^2 (35 N/cm^2): the most cited specific tension of skeletal muscle (Arkin 1938, as listed
by Buchanan, Med. Eng. Phys. 17(7):529-536, 1995, whose primary sources range 39-137 N/cm^2; a
recent systematic review of human values suggests 26.8 N/cm^2). The MyoHand files give F_max
only, so PCSA = F_max / this, and it is S_max of Q_E1N; the user can give another."""
