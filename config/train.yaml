# `svip train` and `svip eval --skill` (svip.commands.train / eval_skill): which data the learned
# models of a bimanual skill train on, where they go, and how the policy is evaluated. The models
# themselves are configured in learning.yaml.

skill: insert                          # the bimanual skill's name in the skill domain
aliases: [insertion]                   # other names the loaded models answer to (svip eval --skill)
models_dir: config/skills/insertion/models
demos: data/demos                      # rosbag2 episodes (svip demos)
skills: data/skills                    # the skill dataset (svip segment)

tau:
  objects: [socket, peg]               # one object-centric generator P(tau_o | C_o) per object

policy_data:
  # Clouds re-perceived (svip.perception) from the recorded top-camera frames, held between
  # frames as the executive holds them between its 10 Hz observations; each step's clouds are
  # resampled to this many points (the policy takes a random subset of cloud_points of them).
  stored_points: 128
  seed: 0

eval:
  setup: id
  timeout_s: 8.0                       # as the executive's policy_timeout_s
  on_limit: clip
