"""The kinds of León et al.'s grasps (bimanual.human.postures), as names only: what the CLI
offers without loading the hand's model or numpy."""

GRASP_TYPES = ("cylindrical", "claw", "lateral")
ORIENTATIONS = ("vertical", "horizontal")
POSITIONS = ("centre", "extreme")
