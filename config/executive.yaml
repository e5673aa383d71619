# The executive (svip.execution.executive): runs plans on the cell and replans on failure.
max_replans: 2              # replans after a failed step (from the scene as then perceived)
speed: 0.5                  # fraction of the joint velocity limits for primitive motions
lift_height_m: 0.08         # straight up after closing on an object (= the approach height)
grasp_min_opening: 0.08     # a gripper that closed below this holds nothing (0 = closed)
policy_timeout_s: 8.0       # a learned skill that has not succeeded by then failed
motion_time_limit_s: 1.0    # OMPL per re-planned motion
