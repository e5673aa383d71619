# The MuJoCo bridge node (svip_sim_bridge.bridge_node).
/**:
  ros__parameters:
    task: ""                   # the cell task (config/tasks.yaml: insertion, handoff); "": the first
    setup: id                  # a setup of the task (insertion: id, xy-ood, xyh-ood, unreachable, unsafe)
    seed: 0
    mode: realtime             # realtime (operators) or lockstep (evaluation)
    rate_hz: 50.0              # must match config/cell.yaml control.rate_hz
    camera_rate_hz: 10.0       # camera frames per simulated second
    on_limit: reject           # reject or clip commands beyond joint/velocity limits
    depth_scale: 0.001         # metres per 16UC1 depth unit (millimetres, like a RealSense)
    camera_frame: top_camera_optical_frame
    perception_profile: ideal  # what the camera delivers (perception.yaml profiles: ideal, realistic)
    idle_camera_period_s: 1.0  # lockstep and idle: the camera is re-published this often (0: never)
    reset_camera_frames: 20    # lockstep: after a reset (and the start), this many frames at camera_rate_hz of wall time (0: none)
    # The referee's service (svip_msgs/JudgeTrial, evaluation only: the simulator's verdict on a
    # trial). No node of the graph calls it; svip eval --ros and the main job's report do.
    referee_service: referee/judge_trial
    # The cell's state saved for a bridge restarted after its death (svip.cell.bridge_state):
    # it goes on from there, the arms where they were, instead of the setup's start state.
    state_dir: ""              # where ('': the folder svip launch gives the node, SVIP_STATE_DIR)
    snapshot_steps: 5          # control steps between saved states while stepping (0: none saved)
    snapshot_max_age_s: 30.0   # a saved state older than this (wall s) is not restored
    snapshot_sync_s: 1.0       # saved states are flushed to disk (fsync) at most this often
