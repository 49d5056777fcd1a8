"""bimanual: dual-arm grasp planning with physically meaningful wrench-space analysis.

The subpackages follow the pipeline of Sundaram, Porges and Roa (Sundaram et al.):
``bimanual.grasp`` holds the wrench-space analysis, which knows nothing of robots.
Heavy libraries (pinocchio, open3d, python-fcl) are imported only where used.
"""

__version__ = "0.1.0"
