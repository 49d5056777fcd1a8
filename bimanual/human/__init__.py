"""The human hand: MyoSuite's musculoskeletal MyoHand (package ``myo-sim``) with its muscles,
for León et al.'s biomechanical measures (Q_C3 under muscle equilibrium, the fatigue index Q_E1)."""
