# svip bench faults (svip.benchmarks.faults, svip_planner.fault_bench): faults injected into the
# node graph of graphs/cell.yaml (the bridge lock-stepped, as in svip eval --ros) mid-trial.
setup: xyh-ood            # the setup each trial resets to (its seed: the trial's)
perception: realistic     # the bridge's perception profile
# No answer from execute_plan this long (wall s) after the fault: the trial hung. A trial takes
# 30-90 s on 2 shared cores; a replan after a restarted node adds the restart (5-20 s) and a plan.
hang_after_s: 240.0
# After a trial the graph must serve again (the killed node restarted, reset_cell and
# execute_plan answering) within this, else the trial counts as hung and the graph is relaunched.
serve_again_s: 120.0
# When each node is killed (SIGKILL): during the first step of kind `during` (primitive, learned,
# any) whose index in its plan is at least one drawn from first_step, delay_s (drawn) into it.
# The insertion's plan: transit pick transfer (left, socket), the same (right, peg), insert.
node:
  perception:          {during: primitive, first_step: [0, 5], delay_s: [0.2, 1.5]}
  scene_graph_monitor: {during: primitive, first_step: [0, 5], delay_s: [0.2, 1.5]}
  policy_runner:       {during: learned, delay_s: [0.5, 2.5]}   # mid-insertion
  sim_bridge:          {during: primitive, first_step: [0, 5], delay_s: [0.2, 1.5]}
  planner:             {during: any, first_step: [0, 6], delay_s: [0.2, 1.5]}
# World faults (svip bench faults --kind world): injected by the simulated cell
# (svip.cell.world_faults) in svip eval's in-process trials, at a step of kind `during` (as
# above, or a primitive's name) with index at least one drawn from first_step, delay_s
# (simulated, drawn) into it. Nothing that acts is told; sizes are drawn from their ranges.
world:
  # where an object may be set down (world x, y, metres: the xy-ood boxes of both objects and
  # the gap between them) and its footprint's clearance from the other objects'
  area: {x: [-0.30, 0.30], y: [0.375, 0.625], clearance_m: 0.03}
  # out of the gripper mid-transfer (either transfer: steps 2 and 5), onto the table beside it
  knocked_out: {during: transfer, first_step: [0, 5], delay_s: [0.3, 1.5], offset_m: [0.06, 0.10], turn_deg: [-45, 45]}
  # the object the plan picks next, moved while an arm is on its way (the transits: 0 and 3)
  moved_after_planning: {during: transit, first_step: [0, 3], delay_s: [0.1, 0.8], offset_m: [0.05, 0.10], turn_deg: [-30, 30]}
  # from the start of a drawn step (its first look at the scene finds none), the insertion's too
  frames_lost: {during: any, first_step: [0, 6], delay_s: [0.0, 0.0], lasting_s: [1.0, 1.0]}
  # mid-insertion (seen done 1-2 s after it starts); the policy's deadline (executive.yaml
  # policy_timeout_s) stands
  policy_stall: {during: learned, delay_s: [0.2, 0.8], lasting_s: [1.5, 3.0]}
