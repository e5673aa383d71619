# One step of a plan: a motion primitive (planned) or a learned skill (policy).
uint8 MOTION_PRIMITIVE=0
uint8 LEARNED_SKILL=1

uint8 kind
# Operator name (transit, pick, place, transfer, or a skill name such as insertion).
string action
# Grounded symbolic arguments, e.g. ["h_right", "peg"].
string[] arguments
# Joint trajectories for motion primitives (one per arm that moves); empty for learned skills.
trajectory_msgs/JointTrajectory[] trajectories
# The sub-goal the monitor must report before the next step: predicate atoms as text.
string[] subgoal
# Deadline for this step, seconds.
float64 timeout
