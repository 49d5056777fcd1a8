"""The interactive 3D viewer (``bimanual view``): plans, maps and grasp databases in viser.

Only ``bimanual view`` imports this package's server (and with it viser): the planner and
the builders never load it.
"""
