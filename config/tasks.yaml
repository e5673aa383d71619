# The cell's tasks (svip.cell.tasks.TaskRegistry). A task is data: the gym-aloha MJCF it runs
# in, the objects it uses (declared in objects.yaml), the file of its setups (setup names are per
# task), its reward (a reward function that svip.cell.reward provides, by name) and its scripted
# demonstration (a script that svip.demos provides, by name, with its settings file and the
# folder `svip demos` records into). The first task is the default everywhere.
#
#   mjcf       a file among the installed gym_aloha package's assets
#   objects    the declared objects the task's MJCF (or the scene builder) has and its setups
#              place; the first ones are the reward's (insertion: peg, socket; transfer: the
#              object handed over)
#   setups     the task's setups file (relative to config/)
#   reward     insertion | transfer (svip.cell.reward REWARDS)
#   success_hold_s  optional: the success rule must hold this long, consecutively, to count
#              (simulated seconds; default 0, one control step)
#   skill      the BiOperation that completes the task: the referee judges (DoneBiOp <skill>)
#              by the task's success rule
#   episode_limit_s, planning_limit_s  optional: the task's own limits of a trial's simulated
#              time and planning time (default: evaluation.yaml's referee's)
#   demo       {script: insertion | handoff (svip.demos.scripts SCRIPTS), config: its settings
#              file, out: the default output folder of `svip demos --task NAME`}

insertion:
  mjcf: bimanual_viperx_insertion.xml
  objects: [peg, socket, pole, bin]
  setups: setups.yaml
  reward: insertion
  skill: insert
  demo: {script: insertion, config: demos.yaml, out: data/demos}

handoff:
  # ACT's Transfer Cube: the right arm picks the cube, hands it to the left arm.
  mjcf: bimanual_viperx_transfer_cube.xml
  objects: [cube]
  setups: setups_handoff.yaml
  reward: transfer
  # the left holds the cube in the air, the right off it, for 0.5 s: a cube the left finger
  # brushes as it falls from the opened right gripper is not handed over
  success_hold_s: 0.5
  skill: handoff
  demo: {script: handoff, config: demos_handoff.yaml, out: data/demos/handoff}

combined:
  # One cell, several skills: the insertion's scene with the handoff's cube and the bin, for
  # goals that chain both learned skills with primitives (setups_combined.yaml; each setup
  # brings its goal). No scripted demonstration: its skills were learned in their own tasks.
  mjcf: bimanual_viperx_insertion.xml
  objects: [peg, socket, cube, bin]
  fixtures: [bin]
  setups: setups_combined.yaml
  # the referee judges each skill's DoneBiOp by the success rule of the task it was learned in
  skills:
    insert: {reward: insertion}
    handoff: {reward: transfer, objects: [cube], success_hold_s: 0.5}
  # a handoff, a drop into the bin and an insertion, each with its transits
  episode_limit_s: 120.0

clearance:
  # The paper's Table-to-Bin Clearance: the Object Handoff scene with more cubes and a bin at
  # the table's top-left corner, the goal every cube in the bin (setups_clearance.yaml). The
  # bin is out of the right arm's reach and the cubes far right out of the left's, so those go
  # from hand to hand: by the learned handoff (the cube it was learned on) or a place where both
  # arms reach. No scripted demonstration.
  mjcf: bimanual_viperx_transfer_cube.xml
  objects: [cube, cube_2, cube_3, cube_4, cube_5, cube_6, cube_7, cube_8, corner_bin]
  fixtures: [corner_bin]
  setups: setups_clearance.yaml
  skills:
    handoff: {reward: transfer, objects: [cube], success_hold_s: 0.5}
  # eight cubes, each a pick and a drop with their transits, some relayed through the other hand
  episode_limit_s: 300.0
  # a plan for each cube (the executive's agenda, executive.yaml agenda_min_literals), each
  # within the 30 s that the other tasks' plans take at most
  planning_limit_s: 240.0
