# Table-to-Bin Clearance's setups (tasks.yaml `clearance`; docs/evaluation.md "One cell,
# several skills"). Keys as in setups.yaml: world = table frame, metres, radians, uniform
# [low, high] ranges. The bin stands where objects.yaml puts it (-0.34, 0.84).

setups:
  table-to-bin:
    # N cubes (`svip eval --objects N`, the setup name table-to-bin:N; without it the least)
    # scattered over the table in front of both arms, each clear of the others. The first
    # lies far right, beyond the left arm's reach (x >= 0.25: 0.72 m or more from its base),
    # so every scene needs a cube handed from the right arm to the left; the others anywhere
    # in the area, those beyond x = 0.24 only the right arm reaches too.
    sampler: scattered
    objects:
      cube: {x: [0.25, 0.32], y: [0.40, 0.60]}
      cube_2: {}
      cube_3: {}
      cube_4: {}
      cube_5: {}
      cube_6: {}
      cube_7: {}
      cube_8: {}
    area: {x: [-0.30, 0.32], y: [0.36, 0.64]}
    yaw: [-0.7853981633974483, 0.7853981633974483]   # a cube: a quarter turn is all turns
    counts: [3, 8]
    # No cube under an arm at the start pose: the arms reach over the table from their bases
    # (x +-0.47) to the grippers at (+-0.18, 0.5), 31 cm up, and the top camera sees a cube
    # beneath a forearm mostly hidden; realistic segmentation's bleeding then gave it the
    # forearm's points (development seeds 7010 and 7015: the first cube at x 0.31-0.32,
    # y 0.45 seen 31 cm up at the gripper; 2 of 100 cubes, all beside the right forearm).
    keep_out:
      - {x: [0.24, 0.50], y: [0.43, 0.57]}
      - {x: [-0.50, -0.24], y: [0.43, 0.57]}
    # centre to centre: a cube's diagonal (0.057) and a gripper's fingers around it
    min_separation: 0.10
    max_tries: 1000
    # the goal, a literal per placed object
    goal_each: (In corner_bin {object})
