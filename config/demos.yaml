# The scripted insertion (svip.demos.scripted): an end-effector-space script like ACT's,
# run through IK and InsertionCell.step. Steps are 50 Hz control steps.

episode_steps: 400
meet: [0.0, 0.5, 0.15]        # where the two objects meet, world frame (docs/evaluation.md)

objects:
  # The arm that holds each object, and how it grasps it from above:
  # grasp_height: gripper-centre height when closing (its fingertips end 1.4 cm lower);
  # grasp_offset: the gripper centre sits this far from the object's centre along the object's
  #   long axis, toward the holding arm, leaving the insertion end free;
  # natural_yaw: the gripper yaw of a straight-down grasp that suits the arm (fingers close
  #   across the object; the yaw + pi alternative is used when nearer the object's yaw).
  socket: {arm: left, grasp_height: 0.025, grasp_offset: 0.02, natural_yaw: 0.0}
  peg: {arm: right, grasp_height: 0.018, grasp_offset: 0.02, natural_yaw: 3.141592653589793}

approach_height: 0.08    # above the grasp pose before descending
lift_height: 0.10        # lifted this much right after closing
pre_insert_gap: 0.10     # each object's centre this far (in x) from the meet point before inserting
insert_gap: 0.047        # ... and at the end: 0.05 puts the peg's tip on the pin; 3 mm of press

gripper:
  open: 1.0
  closed: 0.0

# Step at which each phase ends (the waypoint is reached); the last pose is held to the end.
phases:
  approach: 90           # start pose -> above the grasp, interpolated in joint space
  descend: 130           # straight down to the grasp pose, gripper open
  close: 150             # close the gripper
  lift: 190              # lift straight up
  meet: 260              # carry to the pre-insertion poses at the meet point
  insert: 340            # slide the peg into the socket
