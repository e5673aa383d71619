# The evaluation harness and its referee (svip.evaluation.referee): the simulator's judgement
# of a trial. Nothing that acts reads these rules or the truth they are judged on.
referee:
  # One episode limit for every agent (SViP and the baselines): a trial fails once its
  # simulated time, counted over every executed control step (replans included), passes it.
  # SViP's longest successful trials (unreachable, unsafe: 11 steps, a replan) take 20-45 s.
  episode_limit_s: 60.0
  # A trial whose planning (wall time, all attempts together) exceeds this fails (docs/evaluation.md).
  planning_limit_s: 60.0
  # Objects that are obstacles wherever a setup places them (no skill of the task involves
  # them): the pole of `unsafe`.
  obstacles: [pole]
  # An obstacle must end with its axis within this of vertical ...
  upright_max_tilt_deg: 10.0
  # ... and may touch nothing but these (geom-name substrings): the fingers that pick or
  # place it, the table and pads it stands on.
  allowed_obstacle_contacts: [gripper_finger, table, "pad/"]
  # On(o, r): o's centre within this of its resting height on r's surface.
  rest_height_tolerance_m: 0.02
# Trials fanned out over Ray (svip eval --workers N, svip tables --workers N;
# svip.evaluation.workers).
workers:
  # A local Ray's object store: a trial's record is a few kB (Ray's default takes 30 % of the
  # memory; its floor is 75).
  object_store_mib: 80
  # PYTHONHASHSEED of every worker when the driver has none: the planner's search visits sets of
  # names in hash order, so the workers' plans equal those of a serial run on this hash seed.
  hash_seed: "0"
