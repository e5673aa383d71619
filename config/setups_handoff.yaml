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
  tilted:
    # The cube leaning on the fixed bar `wedge` (objects.yaml) at 15-40 deg: one bottom edge on
    # the table, its bottom face on the bar's top edge, so its cloud is turned about a
    # horizontal axis (the bar's, world y). Drawn: the tilt, then where along the bar.
    fixtures: [wedge]
    objects:
      cube:
        lean:
          support: wedge
          side: 1         # the bar's own +y side (turned by 90 deg: world -x, the middle's)
          tilt: [0.2617993877991494, 0.6981317007977318]  # 15-40 deg
          along: [-0.08, 0.08]                        # y 0.42-0.58
    yaw: [0.0, 0.0]
    settle_s: 2.0

