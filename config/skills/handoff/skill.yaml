# The object handoff, ACT's Transfer Cube (svip segment data/demos/handoff found it; tasks.yaml
# `handoff`). The folder's other files: domain.pddl, stream.pddl, skill_grasps.json, effect.json
# (svip segment data/demos/handoff --out data/skills-handoff), models/ (svip train --skill
# handoff). svip.skills.registry reads this file.
name: handoff                # the PDDL action's name; the folder's name must be the same
task: handoff                # the cell task whose demonstrations it was cut from (svip demos)
# object -> the arm that holds it at the skill's start (G_pre: the right holds the cube, the
# left is free near it; the effect, +AtGrasp(left, cube) -AtGrasp(right, cube), hands it over)
holders: {cube: right}
policy_objects: [cube]                 # object clouds in the policy's input order (policy.pt)
tau_objects: [cube]                    # one object-centric generator P(tau_o | C_o) per object
# The handover is a pause (the taker closes, the giver waits, then opens) in states the 50
# demonstrations pass within a millimetre of each other: trained on them alone the policy opened
# the giver when the taker's fingers were 3 steps ahead of a demonstration's. Blurring where the
# arms are (svip.learning.policy_data; std in rad and gripper units) makes its map smooth there.
policy_augment: {proprio_noise: 0.01}
