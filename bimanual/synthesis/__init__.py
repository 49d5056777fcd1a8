"""Grasp synthesis: approach rays, closure, evaluation of unimanual grasps, database builds."""
