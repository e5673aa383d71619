# One step of a plan: a motion primitive (planned) or a learned skill (policy).
uint8 MOTION_PRIMITIVE=0
uint8 LEARNED_SKILL=1

uint8 kind
# The PDDL action: a primitive (transit, pick, place, transfer, drop) or a learned skill (insert,
# handoff).
string action
# Grounded arguments as "parameter=value", e.g. ["?h=right", "?o=peg", "?g=g4"].
string[] arguments
# Joint trajectories for motion primitives (one per arm that moves); empty for learned skills.
trajectory_msgs/JointTrajectory[] trajectories
# The sub-goal the monitor must report before the next step: predicate atoms as text.
string[] subgoal
# Deadline for this step, seconds (not filled by the planner: 0).
float64 timeout
