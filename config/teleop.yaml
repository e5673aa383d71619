# Teaching by teleoperation (`svip teleop`, svip.teleop): an operator drives one gripper at a
# time in Cartesian steps of its gripper-centre frame (svip.cell.kinematics), opens and closes
# it, and the episode is recorded as `svip demos` records its scripted ones. Lengths in metres,
# angles in degrees, ticks are 50 Hz control steps.

# One press moves the selected gripper's target this far along a world axis, or turns it this
# much about a world axis through the gripper centre. A key's capital (Shift) is the fine step.
step_m: 0.01
fine_step_m: 0.002
step_deg: 5.0
fine_step_deg: 1.0
# A press is carried out over this many ticks (a held key repeats at about 12 presses a
# second); more when a joint would otherwise pass its velocity limit, up to max_ticks.
ticks_per_press: 4
max_ticks: 32
# A press whose IK solution moves a joint further than this (rad) is refused: the arm would
# swing through a different posture (a wrist flipping over) to reach a nearby pose.
max_joint_jump_rad: 0.6
# Opening or closing the gripper ramps its command over this many ticks; a wait holds still.
gripper_ticks: 10
wait_ticks: 5
# Ticks held still after the last press, so the episode's end is a settled state.
settle_ticks: 10

# key -> what it does. move/turn: a world axis and a sign; gripper: open | close; arm: select
# that arm; wait: hold still. Keys are single characters (their capitals are the fine steps of
# move and turn keys, so those must be lower-case letters).
keys:
  w: {move: x, sign: 1}
  s: {move: x, sign: -1}
  a: {move: y, sign: 1}
  d: {move: y, sign: -1}
  r: {move: z, sign: 1}
  f: {move: z, sign: -1}
  u: {turn: x, sign: 1}      # roll
  j: {turn: x, sign: -1}
  i: {turn: y, sign: 1}      # pitch
  k: {turn: y, sign: -1}
  o: {turn: z, sign: 1}      # yaw
  l: {turn: z, sign: -1}
  c: {gripper: close}
  v: {gripper: open}
  "1": {arm: left}
  "2": {arm: right}
  ".": {wait: true}
