# `svip train` and `svip eval --skill` (svip.commands.train / eval_skill): which data the learned
# models of a bimanual skill train on, where they go, and how the policy is evaluated. The models
# themselves are configured in learning.yaml.

# The models go into the skill's folder, config/skills/<skill>/models/ (--out elsewhere); its
# skill.yaml says which objects get a trajectory generator and the policy's cloud order.
skill: insert                          # the bimanual skill (its PDDL action and folder name;
                                       # svip train --skill NAME trains another)
demos: data/demos                      # rosbag2 episodes (svip demos)
dataset: data/skills                   # the skill dataset (svip segment)

# Where another skill's demonstrations and skill dataset are (a skill not listed: demos and
# dataset above); --demos and --skills override.
skill_data:
  handoff:
    demos: data/demos/handoff          # svip demos --task handoff
    dataset: data/skills-handoff       # svip segment data/demos/handoff --out data/skills-handoff

policy:
  # The policy head svip train uses (learning.yaml's policy.model.head unless set here;
  # --head overrides both). From the same 50 demonstrations, full runs, 50 ID G_pre trials
  # (seeds 1000-1049): diffusion 43/50 (execute 8, DDIM 10), 38/50 (execute 4), 43/50
  # (execute 16), 42/50 (DDIM 25); regression 50/50. The scripted demonstrations are
  # unimodal, and the diffusion head's sampling noise left the peg on the socket's rim.
  head: regression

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
