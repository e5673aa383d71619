# The TAMP planner (svip.planning.tamp) and its streams (svip.planning.streams).

skills: [insert]                # the skills planned with (config/skills/<name>/): the domain is their union
goal: "(DoneBiOp insert)"       # the default goal: the demonstrated bimanual insertion
time_limit_s: 60.0              # a trial whose planning exceeds this fails (docs/evaluation.md)

search:
  algorithm: astar              # astar or gbfs (the symbolic skeleton search)
  heuristic: ff                 # ff, hadd, hmax, blind
  weight: 2.0                   # weighted A*
  max_depth: 3                  # levels of optimistic stream outputs feeding each other
  stream_cost: 0.01             # cost of one stream action before its effort
  effort_weight: 1.0
  max_generator_failures: 30    # a generator on the same inputs that failed this often is dropped
  # A test that failed this often for the same values of the named variables (the others
  # varying) is assumed to fail for them from then on: an obstacle at a pose that makes the
  # skill unsafe from every sampled start configuration must be moved, not sampled around.
  # '?q:sample-biop-conf': only for configurations that stream produced; {vars, after}: a
  # count of its own. A pole that blocks two sampled skill starts blocks them all.
  generalize:
    test-safe-biop: ["?o", "?p"]
    test-cfree-conf: {vars: ["?h", "?q:sample-biop-conf", "?o", "?p"], after: 2}
    # '?p@S': poses S sampled for the same inputs. An arm that reached none of three placements
    # of an object in a region (the right arm, Table-to-Bin's corner bin) reaches none there;
    # one it reached (a placement on the table) keeps the region open to it.
    test-reachable: {vars: ["?h", "?p@sample-placement"], after: 3, unless_passed: true}
  generalize_after: 1
  # A generator called since the last failed search gets no new optimistic outputs (its real
  # ones stand for it); a search in that state gives up after this many expanded states, then
  # every generator may sample again.
  disabled_max_expanded: 60
  # Cheap tests (FCL distances, one validator query) evaluated on every combination of real
  # values as soon as they exist, so that no skeleton is bound only to fail on one of them.
  eager_tests: [test-cfree-conf, test-safe-biop, test-biop-grasp]
  # A skeleton's streams are bound tests first (as soon as their inputs are), these last.
  expensive_streams: [plan-free-motion, plan-holding-motion]
  # Outputs a cheap generator gives each time a skeleton binds it: the first binds the
  # skeleton, the others become known values (tested eagerly) for the next skeletons.
  batch: {sample-placement: 4}
  # A skeleton found while called generators are disabled that has more actions than the
  # shortest found with all of them enabled is passed over (they sample again) at most this often
  # per planning call: in ID seed 11 the grasp first sampled for the peg had no IK where the peg
  # lay, and the plan had the left arm move the peg across the table for the right one (11
  # actions, not 7).
  max_detours: 2

# BiHoldGrasp (test-biop-grasp, svip.planning.skill_grasps): a learned skill starts only with its
# objects held as in one of its demonstrations (the policy saw no others). In 50 ID trials, every
# insertion whose socket was held 2.5-3.5 deg off the demonstrated axis failed (the grasp
# generator's samples spread over +-5 deg), and so did one whose peg had slid 2 cm along the
# fingers in a failed attempt; held ones from 0 to -2.8 deg, and centres 15-29 mm along the
# axis (the demonstrated: 21-22), all succeeded.
# The demonstrated grasps are each skill folder's skill_grasps.json (svip segment writes it).
skill_grasps:
  dataset: data/skills          # ... without skill folders: the skill dataset's picks (svip segment)
  max_axis_deg: 2.0             # the object's long axis, in the gripper's frame
  max_offset_m: 0.008           # the object's centre, in the gripper's frame
  # A learned grasp outside that window but within these of a demonstrated grasp is turned
  # onto it (the object's axis onto the demonstrated one, its centre to half the window):
  # realistic clouds (noise, eroded masks) put the generator's grasps of a flat-lying peg
  # 2.3-3.7 deg off the perceived box's axis, all outside the window, and the plan failed.
  snap_axis_deg: 6.0
  snap_offset_m: 0.01

streams:
  tau_batch: 8                  # object-centric trajectories sampled per generator call
  q_batch: 8                    # bimanual start/end configurations sampled per call
  # Where objects may be put down (world, metres): boxes on the table, sampled by area. The
  # middle one both arms reach (handovers); the strips before and behind it lie clear of where
  # the arms meet (an obstacle moved out of a skill's way).
  placement_boxes:
    - {x: [-0.20, 0.20], y: [0.38, 0.62]}
    - {x: [-0.30, 0.30], y: [0.28, 0.38]}
    - {x: [-0.30, 0.30], y: [0.62, 0.72]}
  placement_attempts: 200
  placement_clearance_m: 0.02   # free space kept around a placed object
  drop_height_m: 0.08           # into a container (the bin, 6 cm walls) an object is let go of this high
  reach_max_tilt_deg: 10.0      # IsReachable: a grasp from above within this tilt exists (at 30 it
                                # let placements through that no generated grasp reached by IK)
  safety_margin_m: 0.03         # SafeBiOp: the predicted closest distance must exceed this
  # a motion's search ends at its first path or once this many configurations were checked for
  # collision (about 0.5 s of one free core): work, not seconds, so that a seed plans the same
  # on a loaded machine (a 0.5 s motion found its path or not with the load)
  motion_checks: 2000
  carry_max_tilt_deg: 20.0      # a carried object tilts at most this far (a pole swung over
                                # on its side fell when it was put down)
  # place-joined (a pair a skill joined, the inserted peg and socket): both arms carry it
  # straight down onto the region until its lower part's floor is this far above it, then let go
  joined_release_m: 0.003
  # place-level (a leaning object, its lean read from its cloud, just picked): turned level and
  # set down on the table this far along its axis toward its low end from where it leaned,
  # clear of the bar under its raised end (the peg's level footprint reaches 60 mm from its
  # centre, the bar up to 58 mm); then each further placement_clearance_m (3 more) if not clear
  leaning_set_down_shift_m: 0.08
  collision_padding_m: 0.005    # obstacles inflated by this
  conf_clearance_m: 0.01        # test-cfree-conf: an arm (at any configuration, a skill's start
                                # too) keeps this from objects; whether a skill's motion keeps
                                # clear of them is SafeBiOp's question (the learned validator)
  geometric_grasp:              # grasps of upright objects no demonstration grasped (the pole)
    heights: [0.35, 0.5, 0.65]  # along the object, from its foot (0) to its top (1)
    pitches_deg: [0.0, 30.0]    # the gripper level (0) or tilted down
    yaw_offsets_deg: [0.0, -30.0, 30.0]  # the approach turned from the arm's heading
    approach_m: 0.08            # level approach, ending above the grasp ...
    slide_m: 0.05               # ... by this, then straight down onto it
    lying_offsets: [0.0, -0.4, 0.4]  # one lying down (fallen over): from above, along its axis
