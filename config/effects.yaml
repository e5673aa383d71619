# Observable effects of learned bimanual skills (svip.skills.effects): what `svip segment`
# writes as effect.json beside a skill's domain, and how a watcher debounces it.
# Lengths in metres, angles in degrees.

# The effect as a demonstration shows it: its last `frames_per_demo` camera frames of the
# contact-rich part when it runs to the end of the demonstration (the insertions do), else the
# first ones of T_eff. Two objects both held at the skill's start (the insertion's peg and
# socket) are read from the held account (`held_account` below), others from the perceived
# frames that saw both objects.
frames_per_demo: 5

# Tolerance of each component of the relative pose: std_multiple standard deviations of the
# demonstrations' frames (pooled over all of them) plus a floor. At the end of a scripted
# insertion the peg rests against the pin, so the true pose is the same in every
# demonstration (along 100.3 mm); what spreads is the account's reading of it, from the
# objects' boxes as perception fitted them at rest (50 demonstrations, ideal perception: along
# 102.3 +- 2.2 mm, across +-1.7 mm, yaw +-0.6 deg). The floor is what the realistic profile adds
# (its account against the truth at 8 scripted insertions, development seeds 7000-7007: along
# -1.5..+4.7 mm, across up to 7.1 mm, up 1.3 mm, yaw up to 5.2 deg). A peg touching the socket
# from outside is centimetres off (beside it 3 cm across, its tip on the rim 2 cm further
# out, lying across it 90 deg).
std_multiple: 3.0
floor:
  along_m: 0.003   # along the frame object's axis (the insertion's depth)
  across_m: 0.006  # across it, in the table plane
  up_m: 0.008      # vertical
  yaw_deg: 8.0     # the two axes' angle, modulo a half turn

# Extra tolerance on the deep side of `along` (towards the frame object's centre). Once the peg
# is against the pin the learned policy pushes on: the objects stop, the fingers slide along
# them, and the account (which moves the objects with the fingers) reads deeper and deeper
# (development seed 7000: 94 down to 80 mm in 1.1 s while the truth stayed at 100.0-100.4 mm
# with reward 4; the effect was never seen and the policy pulled the peg out). Deeper than the
# demonstrations ended is where only a peg at the pin gets, so that side stays open this far;
# across, up and the axes' angle still hold a peg beside the socket or on its rim out.
deeper_m: 0.04

# EffectWatch: the effect must hold in this many consecutive perceived frames (10 Hz camera)
# before it counts as observed (one lucky noisy frame does not end a skill).
watch_frames: 3

# ... and, for an effect read from the held account, while its relative pose moved less than
# this between two frames (10 Hz): the learned policy brings the peg in at 9-21 mm a frame and
# then, against the pin, the fingers slide by 1-8 mm a frame. On development seed 7004 it was
# stopped on the first frame within tolerance, on its way in, 4 mm short of the pin.
still_m: 0.008

# ... and while the held account reads the child no more than this shallower than the
# demonstrations ended (`along` above the effect's expected; 0: the effect's own tolerance,
# 3 standard deviations plus the floor, 9.6 mm for the insertion). The account reads a peg that
# did not slide in the fingers within a few millimetres of the truth (against the pin up to
# 4.7 mm shallow, 8 scripted insertions, realistic profile; the demonstrations' mean itself
# reads 2 mm shallow of the truth): a learned insertion that jammed in the tube and crept to a
# stop 5-8 mm short of the pin (unreachable dev seeds 7013, 7017) read 103-110 mm, within the
# effect's tolerance, and was taken for done. A slide only makes the account read deeper.
shallower_m: 0.003

# ... and only once the child, coming in, was seen to stop: it moved less than `stop_m` along
# the frame object's axis between two frames (10 Hz). Where it stopped decides (EffectWatch):
# more than `jam_m` and at most `window_m` shallower than the demonstrations ended it is jammed,
# and every later reading deeper than the stop is the fingers sliding along it (taken back to
# the stop) until it is read `release_m` back out. At the pin the learned policy's stop read
# 98-103 mm (expected 102.3), the stop frame itself 0.0-2.3 mm (development seeds 7000-7009,
# xyh-ood, realistic); jams at the socket's mouth read their stop at 118-123 mm (0.5-2.4 mm a
# frame) and then 96-102 mm as the fingers slid 15-23 mm (held-out block 720000, 6 of its 8
# denied trials); the approach moves 5.5-10 mm a frame between 105 and 127 mm
# (docs/decisions.md, "A jammed peg is read where it stopped"). `arrest: null` asks
# for no arrest (the rule off, as before it).
arrest:
  stop_m: 0.0025
  jam_m: 0.008
  window_m: 0.025
  release_m: 0.01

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
  # the grasp takes the object's axis and its centre across from the closed fingers (a level
  # parallel gripper squares an object between them), where their closing axis is within this
  # of level and of square to the object's axis as seen resting (svip.scene_graph.held_account)
  pinch_within_deg: 30.0
