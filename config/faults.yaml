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
