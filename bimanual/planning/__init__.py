"""The bimanual planner (Sundaram et al., Fig. 1), one module per step: grasp pairs, the task's
direction-oriented quality, the unified ranking U^Q, ..."""
