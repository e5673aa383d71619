# The handoff task's setups (tasks.yaml `handoff`, ACT's Transfer Cube; docs/evaluation.md
# "Object Handoff"). Keys as in setups.yaml: world = table frame, metres, radians, uniform
# [low, high] ranges, a rollout is (setup, seed).

setups:
  id:
    # ACT's sampler: the demonstrations' distribution.
    objects:
      cube: {x: [0.0, 0.2], y: [0.4, 0.6]}
    yaw: [0.0, 0.0]
  ood:
    # Anywhere on the right half the right arm reaches with a top grasp, any yaw (the box is
    # checked by IK over many seeds in test/test_handoff_setups.py).
    objects:
      cube: {x: [0.0, 0.35], y: [0.25, 0.75]}
    yaw: [-3.141592653589793, 3.141592653589793]
