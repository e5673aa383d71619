# The policy runner (svip_policy.policy_runner, node `policy_runner`): action run_skill
# (svip_msgs/action/RunSkill) streams the learned policy's actions to the bridge (topic `action`,
# 14 numbers at rate_hz) from joint_states and perception/points, until the scene graph monitor
# sees the sub-goal (the skill's observable effect) or the deadline passes. The checkpoint is the one `svip train`
# writes; a relative file name is looked up in models_dir (relative to config/ unless
# absolute). A missing checkpoint stops the node with an error naming the file. Empty
# parameters ("", [""]) are the skill folder's (config/skills/<skill>/: skill.yaml, models/).
/**:
  ros__parameters:
    skill: insert                    # the skill (config/skills/<skill>/, its PDDL action) whose policy this node runs
    skills: [""]                     # several skills run by this node, each from its own folder ([""]: `skill` alone; the combined task's [insert, handoff])
    models_dir: ""                   # "": the skill folder's models/
    policy: policy.pt                # BimanualPolicy (svip.learning.policy)
    objects: [""]                    # object clouds in the policy's order ([""]: skill.yaml's policy_objects),
                                     # cut out of perception/points by label (svip.perception.labels)
    rate_hz: 50.0                    # actions per second (the cell's control rate)
    default_timeout_s: 8.0           # deadline of a goal whose timeout_s is 0 (executive.yaml)
    max_timeout_s: 120.0             # a longer timeout_s is a bad request
    subgoal: ""                      # sent to the scene graph monitor's wait_for_subgoal ("": (DoneBiOp <skill>)):
                                     # the skill's observable effect (effect.json) seen in perception
    monitor_action: wait_for_subgoal
    min_cloud_points: 10             # fewer points of an object: it is not seen in that cloud
    clip_grippers: true              # gripper commands into [0, 1] (joint limits: the bridge's on_limit)
    max_joint_age_s: 2.0             # joint_states silent this long during a run (the bridge lost): the run ends (reason error), no more actions
    max_view_age_s: 0.18             # no action while the newest cloud's frame is older than this behind the newest joint state (their stamps, the cell's clock): in process the policy's view is 0.06-0.14 s old (the realistic latency, the 10 Hz camera), plus a control step
    max_wait_s: 10.0                 # each action from a joint state newer than the last action's and a view within max_view_age_s; the run waits for them (its deadline moved on by each wait) up to this many wall seconds, then acts on what it has; below the planner's service_timeout_s (20), its margin on the runner's deadline
    feedback_period_s: 0.2           # feedback (steps, elapsed) this often (wall seconds), also while no action goes out
    threads: 1                       # torch threads: 1 keeps chunk latency low (2 threads on a busy
                                     # 2-core machine: ~300 ms per diffusion chunk instead of ~15 ms)
