# Observable effects of learned bimanual skills (svip.skills.effects): what `svip segment`
# writes as effect.json beside a skill's domain, and how a watcher debounces it.
# Lengths in metres, angles in degrees.

# The effect as a demonstration shows it: its last `frames_per_demo` perceived frames of the
# contact-rich part when it runs to the end of the demonstration (the insertions do), else the
# first ones of T_eff. Only frames where perception saw both objects count.
frames_per_demo: 5

# Tolerance of each component of the relative pose: std_multiple standard deviations of the
# demonstrations' frames (pooled over all of them) plus a floor. The demonstrations are
# scripted and agree to half a millimetre; the floor is what perception can be off by on the
# relative pose of two objects seen in the same frame: the depth noise model moves the
# perceived centres by a few millimetres, a segmentation mask off by 1-3 px moves a partly
# hidden peg's centre along its axis by up to half of that, a camera pose error is common to
# both objects (3 mm / 0.3 deg moves their relative pose by under 0.5 mm at 7 cm). A peg
# half-way into the socket sits 9 mm further out than at the end, one beside it 3 cm to the
# side: the floors keep both outside.
std_multiple: 3.0
floor:
  along_m: 0.005   # along the frame object's axis (the insertion's depth)
  across_m: 0.006  # across it, in the table plane
  up_m: 0.008      # vertical
  # the two axes' angle, modulo a half turn: the inserted peg shows the camera some 30 px (most
  # of it is in the socket or under the gripper) and its perceived axis swings by up to 21 deg
  # under the depth noise model while the tube holds it within a degree (policy rollout, seed
  # 1003, missed with 8 deg); a peg lying across the socket is 90 deg off
  yaw_deg: 20.0

# A peg pushed further in than the demonstrations ended hides more of itself in the socket: the
# centre of its visible part reads deeper (the learned policy's rollouts: along 0.061-0.062 m
# where the demonstrations ended at 0.070). Nothing touching the socket from outside reads
# deeper than an inserted peg (beside it: 3 cm across; its tip on the closed end or on the rim:
# along 0.12-0.13 m), so the deep side of `along` gets this much more.
deeper_m: 0.015

# EffectWatch: the effect must hold in this many consecutive perceived frames (10 Hz camera)
# before it counts as observed (one lucky noisy frame does not end a skill).
watch_frames: 3

# The held account (svip.scene_graph.held_account): where two held objects are by the grasps
# fixed at their picks and forward kinematics; an effect whose objects are both held at the
# skill's start (the insertion) is read from it, by `svip segment` and by the watchers alike.
held_account:
  # an object's resting view counts towards its grasp while no gripper centre is this near
  # (a gripper closing over an object hides part of it from the camera)
  clear_m: 0.10
  rest_frames: 5     # the grasp is fixed from the median of this many resting views
  # a held object whose seen points lie (median) this far below the box the account puts it
  # in has fallen: the account ends (moving by a centimetre or two in the fingers is beyond
  # what perception of a held object can tell, see svip.scene_graph.held_account)
  agreement_m: 0.05
