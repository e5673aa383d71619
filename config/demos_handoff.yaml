# The scripted handoff (svip.demos.handoff, tasks.yaml `handoff`): the giver (right arm) picks
# the cube from above, carries it over the meet point and turns it toward the taker; the taker
# (left arm) comes in level and closes on the cube's other half; the giver opens and backs off.
# Lengths in metres, angles in radians; steps are 50 Hz control steps.

episode_steps: 500          # the last phase ends at 400: the taker then holds the cube still
object: cube
meet: [0.01, 0.5, 0.24]    # the cube's centre during the handover, world frame
# Each episode's meet point is drawn uniformly within meet +- meet_spread (x, y, z), from the
# setup's seed (svip.demos.handoff.HandoffConfig.meet_point): the handovers then differ, so the
# policy learns the release from what it sees, not one memorised pose.
meet_spread: [0.02, 0.0, 0.02]

give:
  arm: right
  # Gripper-centre height when closing on the cube lying on the table: its fingertips (1.4 cm
  # further) 2.2 cm below the cube's top, so 1.8 cm of the cube stays free for the taker.
  grasp_height: 0.032
  natural_yaw: 3.141592653589793   # the top grasp's yaw that suits the right arm
  approach_height: 0.08      # above the top grasp before descending
  lift_height: 0.10          # lifted this much right after closing
  withdraw_gap: 0.10         # it backs off this far after opening
take:
  arm: left
  # The taker's gripper centre stops this far from the cube's centre, along its approach: its
  # fingertips 1.6 cm onto the cube, 2 mm short of the giver's.
  grasp_offset: 0.018
  reach_gap: 0.10            # it first stops this much further back

gripper:
  open: 1.0
  closed: 0.0

# Step at which each phase ends (its waypoint is reached); the last pose is held to the end.
phases:
  give:
    approach: 90             # start pose -> above the cube, interpolated in joint space
    descend: 130             # straight down, gripper open
    close: 150               # close on the cube
    lift: 190                # straight up
    carry: 250               # to above the meet point, still pointing down
    turn: 300                # turn level toward the taker, in the arm's vertical plane
    # The giver opens at once when the taker's fingers have closed: no pause in which nothing
    # moves (a policy cannot tell how long it has waited, and one fed such pauses kept the giver
    # half-closed, commanding inside the fingers' dead band on the cube), and a short opening
    # (the fingers move as soon as the command passes the cube's width).
    hold: 352                # hold while the taker closes
    release: 356             # open
    withdraw: 400            # back off
  take:
    depart: 200              # the taker waits at the start pose until this step ...
    approach: 300            # ... then to reach_gap behind its grasp, in joint space
    reach: 335               # in, level, gripper open
    close: 350               # close on the cube's free half (before the giver opens)
