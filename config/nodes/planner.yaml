# The planner node (svip_planner.planner_node, node `planner`): service plan_task
# (svip_msgs/srv/PlanTask) and action execute_plan (svip_msgs/action/ExecutePlan), the SViP
# TAMP planner and the executive over the node graph (RosCell: perception/points +
# perception/objects + joint_states in; {left,right}/joint_trajectory and the policy runner's
# run_skill out; get_cell_status for the bridge's time, busy arms and task success).
/**:
  ros__parameters:
    switching: learned               # learned (the generators of svip train, shipped) or demonstrations (skill dataset of svip segment)
    dataset: data/skills             # skill dataset folder (relative to the project root) for demonstrations
    skills: [""]                     # the skills planned with (config/skills/<name>/); [""]: planner_config's skills
    models_dir: ""                   # svip train folder (relative to config/) of the one skill planned with, for learned; "": each skill folder's models/
    planner_config: planner.yaml     # domain, default goal, search and streams (under config/)
    executive_config: executive.yaml # replans, speeds, policy timeout (under config/)
    regions: [""]                    # named table regions goals may use, "NAME:X,Y,HALF_X,HALF_Y" (metres)
    fixtures: [""]                   # the task's fixtures (tasks.yaml `fixtures`: the combined task's bin), regions where objects.yaml puts them
    plan_timeout_s: 0.0              # plan_task's limit when a request gives 0 (0: planner.yaml's)
    max_plan_timeout_s: 600.0        # a longer plan_task timeout is a bad request (a service cannot be cancelled)
    skills_run_by_runner: [""]       # learned skills (PDDL actions) the policy runner runs, each on its effect's objects; [""]: every skill with an effect in the planner's skill folders (planner.yaml's skills)
    camera_period_s: 0.1             # 1 / the bridge's camera_rate_hz: how old a frame may be
    observe_timeout_s: 20.0          # wall seconds to wait for a joint state and a perception frame
    service_timeout_s: 20.0          # wall seconds to wait for a service reply or an action acceptance
    trajectory_timeout_s: 60.0       # wall seconds beyond 2x a trajectory's duration before giving up
    policy_timeout_scale: 1.0        # the runner's (wall-clock) deadline = executive.yaml's policy_timeout_s x this
    effect_grace_s: 2.0              # after that deadline, wall seconds the monitor has to report the skill's effect (perception lags the cell)
    hold_retry_s: 0.2                # after a policy, a hold the bridge refused (the policy's last actions still on their way) is made again this long after, twice at most
    reset_settle_s: 0.5              # after a reset is seen, frames received this soon are dropped (in flight)
    task: ""                         # the cell task (config/tasks.yaml) whose setups name the objects placed; "": the default
    min_points: 8                    # fewer points: the object is not seen
    threads: 1                       # torch threads (learned switching)
    subgoal_timeout_s: 5.0           # a step counts once the scene graph monitor reports its observable effects within this (wall s); 0: off
    learned_models: in_process       # learned switching: where the streams get the models: in_process (loaded in this node from each skill's models/) or service (the graph's switching_conditions and feasibility nodes, one request per stream call; the same plans for the same seeds)
    switching_service: get_switching_condition  # learned_models service: the switching-condition service ({skill}: the skill's name, one service per skill)
    feasibility_service: check_feasibility      # learned_models service: the feasibility service ({skill} as above)
    status_attempt_s: 3.0            # a get_cell_status request unanswered this long is sent again (a restarted bridge may not have matched this client yet), up to service_timeout_s: then the bridge is lost
    accept_timeout_s: 5.0            # an action goal (run_skill, wait_for_subgoal) unanswered this long is sent again
    peer_silence_s: 5.0              # an action server with no feedback this long while it runs a goal is lost (runner: every 0.2 s, monitor: 0.5 s): the step fails and the executive replans
    peer_return_s: 30.0              # how long a lost action server has to be back (restarted by the launcher) before the step fails
    skill_resumes: 1                 # a learned skill whose policy runner was lost goes on this often once the runner is back (from where the cell is: the policy is closed-loop)
    rejected_topic: sim_bridge/rejected  # where the cell reports a refused trajectory (std_msgs/String): the bridge's; the real cell's adapter's is cell_adapter/rejected
    state_dir: ""                    # where the executive's held record is saved for a restarted planner ('': the folder svip launch gives the node, SVIP_STATE_DIR)
