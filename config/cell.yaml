# The simulated ALOHA cell (see docs/evaluation.md "The cell").
# Read by svip.cell.scene and svip.cell.env; the objects are in objects.yaml. Lengths in metres,
# angles in radians.

# The gym-aloha MJCF is the task's (tasks.yaml `mjcf`), found inside the installed gym_aloha
# package's assets folder; every task's MJCF has the same two arms and table.

control:
  rate_hz: 50            # one InsertionCell.step per 0.02 s
  physics_substeps: 10   # 10 MuJoCo steps of the model's 0.002 s per control step
  timestep: 0.002        # checked against the model; a mismatch is an error

arms:
  # Arm name -> MJCF prefix of its bodies, joints and actuators.
  left: vx300s_left
  right: vx300s_right

# The six arm joints, in action order (the MJCF names are "<prefix>/<joint>").
arm_joints: [waist, shoulder, elbow, forearm_roll, wrist_angle, wrist_rotate]
finger_joints: [left_finger, right_finger]

# Start pose per arm (docs/evaluation.md): six joints, then the two finger joints.
start_pose:
  arm: [0.0, -0.96, 1.16, 0.0, -0.3, 0.0]
  fingers: [0.02239, -0.02239]

limits:
  # Joint position limits come from the MJCF joint ranges.
  # Velocity limits are not in the MJCF: the Interbotix vx300s URDF gives pi rad/s per joint.
  # A command may move each arm joint target by at most velocity * (1 / rate_hz) from the
  # previous target.
  velocity: [3.14159, 3.14159, 3.14159, 3.14159, 3.14159, 3.14159]
  tolerance: 1.0e-6      # slack on both checks for floating-point round-off

gripper:
  # Normalized gripper command g in [0, 1] -> left finger joint target
  # closed + g * (open - closed); the right finger gets the negative. These are the finger
  # actuators' ctrlrange ends in the MJCF (0.021 .. 0.057).
  closed: 0.021
  open: 0.057
  # The gripper-centre site, added to each "<prefix>/gripper_link" body: between the two
  # fingers, 1.4 cm behind the fingertips (which end at x = 0.154 in that frame). Its frame is
  # the gripper_link frame: x points out of the gripper, y is the fingers' closing axis.
  centre_site: gripper_centre
  centre_offset: [0.14, 0.0, 0.0]

# The objects (peg, socket, the unsafe setup's pole, the bin) are declared in objects.yaml.

contacts:
  # Geom names of the cell parts the insertion reward looks at (ACT's InsertionTask contact
  # pairs); the peg's geom and the socket's `walls` and `pin` parts are in objects.yaml.
  table: table
  left_finger: vx300s_left/10_left_gripper_finger
  right_finger: vx300s_right/10_right_gripper_finger

pads:
  # Flat named regions on the table, visual only (no collision), for later goals.
  # Each: {name, x, y, half_x, half_y, rgba}. Geom name: "pad/<name>". None by default.
  thickness: 0.0005
  regions: []

kinematics:
  # IK of the gripper-centre site's 6-D pose (svip.cell.kinematics): damped least squares on
  # MuJoCo Jacobians, joints clamped to their ranges, random restarts.
  position_tolerance: 1.0e-3     # success: within 1 mm ...
  rotation_tolerance_deg: 0.5    # ... and 0.5 degrees of the target
  converge_position: 1.0e-5      # iterate until this close (well inside the tolerance)
  converge_rotation: 1.0e-4      # rad
  damping: 1.0e-2                # DLS damping lambda
  max_step: 0.4                  # rad per iteration, per joint
  max_iterations: 60
  restarts: 12                   # random joint configurations tried after the initial guess
  reachable_restarts: 4          # fewer for the cheap is_reachable check
  seed: 0                        # restarts are drawn from a generator with this seed
