# The scene graph monitor (svip_perception.scene_graph_monitor).
/**:
  ros__parameters:
    config: scene_graph.yaml     # thresholds, hysteresis, arms and regions (under config/)
    publish_rate_hz: 1.0         # the latest graph is re-published this often (0: only on change)
    publish_depth: 50            # history kept by the transient-local scene_graph publisher
    wait_for_objects: true       # a joint state waits for perception output stamped at or after it
    max_wait_s: 1.0              # ... for at most this much wall time
    objects: [peg, socket, pole] # object names a sub-goal may name before they are seen
    fixtures: [""]               # the task's fixtures (tasks.yaml: the combined task's bin): regions where objects.yaml puts them, not objects
    regions: [""]                # named table regions, "NAME:X,Y,HALF_X,HALF_Y" (metres), as the planner's: steps' sub-goals On them (a setup's pad)
    frame_id: world
    feedback_period_s: 0.5       # feedback of a waiting sub-goal this often
    camera_period_s: 0.1         # the camera's period (the bridge's 1 / camera_rate_hz, cell s): an effect watch's lengths per frame are of it, taken times the time between the observations it gets (EffectWatch.update's frames)
    max_goals: 6                 # sub-goals watched at the same time (more are refused)
    skills: [insert]             # skills (config/skills/<name>/) whose effect.json answer (DoneBiOp skill)
    state_dir: ""                # where the held account is saved ('': the folder svip launch gives the node, SVIP_STATE_DIR)
