# The bimanual insertion (svip segment data/demos found it; see docs/evaluation.md). The
# folder's other files: domain.pddl, stream.pddl, skill_grasps.json, effect.json (svip segment),
# models/ (svip train). svip.skills.registry reads this file; adding a skill is adding a folder.
name: insert                 # the PDDL action's name; the folder's name must be the same
task: insertion              # the cell task whose demonstrations it was cut from (svip demos)
# object -> the arm that holds it during the skill (as demonstrated: the domain's BiHoldGrasp)
# TODO: config/setups.yaml's unreachable.holders repeats this (the `unreachable` sampler's);
# take it from this skill folder (svip.skills.registry) there
holders: {peg: right, socket: left}
policy_objects: [peg, socket]          # object clouds in the policy's input order (policy.pt)
tau_objects: [socket, peg]             # one object-centric generator P(tau_o | C_o) per object
