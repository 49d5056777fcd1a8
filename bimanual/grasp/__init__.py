"""Wrench-space grasp analysis on a contact set alone (pure numpy/scipy, no robot).

Modules, one concept each:
  contacts      the contact set: positions, inward normals, friction, actuators
  cones         friction cones, linearised and exact (closed-form support)
  wrench_space  GWS_S, GWS_F, GWS_U and point sets (OWS) as support functions
  epsilon       Q-epsilon: incremental hull growth, and a plain qhull reference
  ray_shooting  Q-alpha along a task direction (Sundaram et al., Alg. 1 and 2)
  realizable    largest normal force per contact from finger Jacobians and torque limits
  ows           Object Wrench Space and Q-alpha - Q-alpha_OWS
  metrics       Q_A1..Q_D2 (the characterisation paper) and Q_C3 (León et al.)
  volume_max    Monte Carlo Volume_max of Q_C2 (León et al., Appendix 2)
  normalization thresholds (the characterisation paper Table 7) and grades (Table 5)
  analysis      correlation matrices and sensitivity indices SI, GSI, GSI_N
"""
