# The executive (svip.execution.executive): runs plans on the cell and replans on failure.
# Replans after a failed step (from the scene as then perceived), per goal; a goal planned by
# agenda has them per placement (a run of three cubes failed twice on the first, which it then
# put in the bin, and gave up at the third's first failed pick)
max_replans: 2
# After a failed step, before the replan, and before the next placement of a goal planned by
# agenda, the arms that hold nothing go to their start poses (gripper open): the plan's motions
# start from where the arms are, and one left beside the other arm after a failed skill had no
# path out that the planner found
home_empty_arms: true
# An empty arm returning into a learned skill's start (a handoff's taker, around the cube the
# other holds) comes in this far straight along its gripper's axis, as the demonstrations' taker
# does; a planned motion's last segment, in any direction, pushed the cube in the giver's fingers
skill_approach_m: 0.06
speed: 0.5  # fraction of the joint velocity limits for primitive motions
# ... while carrying an object: a fast carry swings an object held off its centre in the grasp
# (the peg, held 2 cm from its centre, pitched 6-8 deg at 0.5 and missed the socket)
holding_speed: 0.15
lift_height_m: 0.08  # straight up after closing on an object (= the approach height)
# After opening on a placed object the gripper backs off along its own axis this far: up from a
# grasp from above, out sideways from a side grasp (reversing the approach slid the open
# fingers up a standing pole and swept it over)
release_retreat_m: 0.08
release_settle_s: 0.4  # ... after the fingers were commanded open (they lag ~0.5 s)
# A drop into a container from fingers that close vertically (one below the object) turns the
# open gripper this far about its axis first: the object lay on the lower finger and was dragged out
drop_tip_deg: 90.0
grasp_min_opening: 0.08  # a gripper that closed below this holds nothing (0 = closed)
policy_timeout_s: 8.0  # a learned skill that has not succeeded by then failed
motion_time_limit_s: 1.0  # OMPL per re-planned motion
# A motion not found within motion_time_limit_s is sought once more this long before its step
# fails: a failed step costs a replan (seconds to a minute), a longer search a few seconds.
motion_retry_time_limit_s: 5.0
carry_max_tilt_deg: 20.0  # a carried object tilts at most this far from how it was picked
# A measured start or a demonstrated goal that touches a padded object shape (a held peg at a
# skill's start, 1 cm from the socket) is left or reached by a straight move from the nearest
# free configuration within this joint distance.
motion_endpoint_slack_rad: 0.08
# A motion blocked by the other arm (a plan made with it elsewhere) that the other arm's start
# pose would clear: move the other arm there first, and back before its own next step.
make_way: true
at_conf_tolerance_rad: 0.05  # an arm this close in every joint is at a configuration
# An arm this far from its command in some joint (held back by a contact) gets its command
# brought onto it before its next motion (that motion starts where the arm is)
command_lag_tolerance_rad: 0.03
place_tolerance_m: 0.04  # a placed object seen farther than this (xy) from its pose failed
# After a verified pick the object moves with the gripper at the grasp the pick made (the
# object seen resting before it, the gripper by forward kinematics), while it is seen within
# this (plus its half length, across the table) of where that grasp puts it
# (svip.execution.held): the camera reads held objects badly (a held socket's box 85 deg and
# 44 mm off, a held peg's 8.5 cm off, under the realistic profile); farther, perception stands.
held_agreement_m: 0.05
# Before each step, an object that a later step picks from where it rested when the plan was
# made, seen farther (xy) than this from there, fails the step and the executive replans: the
# plan's grasp and motions were made for where it was (a pushed object is missed or knocked).
plan_drift_m: 0.03
# A goal of this many placements (On, In) of different objects or more, and nothing else
# (Table-to-Bin's cubes in the bin), is planned a placement at a time, in the goal's order,
# each from the scene as then seen with those before it kept (svip.execution.executive
# goal_agenda): planned whole, the search's stream instances grew past 20 000 at three cubes
# and it found no plan in 120 s; a placement at a time took 2-15 s each at eight.
agenda_min_literals: 3
