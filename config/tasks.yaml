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
#   skill      the BiOperation that completes the task: the referee judges (DoneBiOp <skill>)
#              by the task's success rule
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
  skill: handoff
  demo: {script: handoff, config: demos_handoff.yaml, out: data/demos/handoff}
