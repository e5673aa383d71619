# The learned models of SViP (paper Sections III-B, III-C), read by svip.learning.fitting.
# Sized for CPU training: everything together (full runs) within 30 minutes on two cores.
# Each section: the model, its diffusion schedule and sampler where it has them, and the
# training runs `full` and `quick` (svip train --quick). Lengths in metres.

# torch.set_num_threads for training and inference. 1, not 2: these models are small, and when
# the two cores are shared (other processes of the cell, other jobs) torch's spinning worker
# threads make 2 threads 8-10x slower than 1 (measured: tau generator 16 samples 1.3 s with 2
# threads vs 0.16 s with 1, at load ~5); alone on the machine 2 threads gain little.
threads: 1

# P(q), q = <q_pre, q_eff>: the 6 arm joints of left and right at the start and at the end of
# the bimanual skill (24 numbers).
q_generator:
  model: {dim: 24, hidden: 128, blocks: 3, step_dim: 64}
  diffusion: {steps: 100, schedule: cosine, clip_sample: 4.0}   # clip in normalized units
  sampling: {method: ddim, steps: 20, eta: 1.0}
  train:
    full: {steps: 4000, batch_size: 128, lr: 1.0e-3, weight_decay: 1.0e-6, ema_decay: 0.995, warmup: 100, seed: 0}
    quick: {steps: 300, batch_size: 64, lr: 1.0e-3, weight_decay: 1.0e-6, ema_decay: 0.99, warmup: 20, seed: 0}

# P(tau_o | C_o): H gripper poses around the grasp, in the frame of the object's cloud.
# The encoder also takes the world-up direction (encoder.up: 1): the top camera's cloud of a
# box cannot tell up from down, so without it the approach direction is free to turn about the
# object's long axis (measured on the 50 demonstration picks: rotation error median ~150 deg).
# The model is SE(3)-equivariant under a rigid transform of cloud and up together. The U-Net
# also crosses its features with directions from the cloud (unet.cross): VN layers alone commute
# with reflections, and a box-shaped cloud is its own mirror image, so without them the wrist
# came out turned by pi about the approach axis in about a third of the samples (held out:
# rotation error mean 60 deg, median 5 deg, for the socket; with them 7 and 5 deg).
tau_generator:
  cloud_points: 64       # points per cloud in each training batch (a random subset)
  world_up: [0.0, 0.0, 1.0]   # up (against gravity) in the world frame of clouds and poses
  model:
    horizon: 16
    encoder: {knn: 8, edge_channels: 16, point_channels: 32, out_channels: 16, invariant_dim: 64, up: 1}
    unet: {channels: [16, 32], kernel: 3, step_dim: 32, cond_dim: 64, time_dim: 8, cross: 4}
  diffusion: {steps: 100, schedule: cosine, clip_sample: null, prediction: sample}   # predicts x_0; no elementwise clip
  clip_norm: 4.0         # equivariant clip of predicted x_0 vectors (normalized units)
  sampling: {method: ddim, steps: 20, eta: 1.0}
  train:
    full: {steps: 3000, batch_size: 32, lr: 2.0e-3, weight_decay: 1.0e-6, ema_decay: 0.995, warmup: 100, seed: 0}
    quick: {steps: 200, batch_size: 16, lr: 2.0e-3, weight_decay: 1.0e-6, ema_decay: 0.99, warmup: 20, seed: 0}
  # Grasp accuracy in the manifest (svip.learning.grasp_accuracy): picks held out of training
  # (and as many training picks), `samples` per pick, errors of the final grasp pose taken in
  # the best of the sample's forms turned about the object's vertical axis by its symmetry
  # (objects.yaml yaw_symmetry: a box's half turn, the cube's quarter turns).
  evaluation:
    held_out_fraction: 0.2
    samples: {full: 8, quick: 2}
    seed: 0

# xi: predicted closest robot-obstacle distance over the skill from (q_start, p, nu), queried
# by the planner's test-safe-biop at the q generator's q_pre (SafeBiOp: every delta above
# planner.yaml's safety_margin_m, which is also the margin of the held-out scores). Its data set
# (svip.learning.validator_dataset): starts as the planner samples them (the q generator's q_pre,
# and the demonstrations' own), each with the nearest demonstration's skill trajectory moved to
# it, and obstacles beside and around its path, labelled by FCL.
validator:
  model: {q_dim: 12, hidden: 128, layers: 3, delta_clip: 0.3}
  dataset:
    stride: 5            # every 5th step of the skill trajectory (and the last) enters delta
    sampled_starts: {full: 150, quick: 20}   # from the q generator (plus the demonstrations')
    obstacles_per_start: {full: 40, quick: 10}
    held_out_fraction: 0.2   # of the starts, with all their obstacles
    saved_cases: 40      # held-out cases written beside the checkpoint (validator_held_out.npz)
    seed: 0
  obstacles:             # svip.learning.validator_dataset.ObstacleSamplerConfig
    kinds: [pole, cylinder, box]
    x: [-0.25, 0.25]
    y: [0.3, 0.75]
    pole_radius: [0.02, 0.03]         # the unsafe pole (r 17.5 mm, 0.3 m) as perception fits it
    pole_half_height: [0.14, 0.17]
    cylinder_radius: [0.01, 0.03]
    cylinder_half_height: [0.05, 0.2]
    box_half_xy: [0.01, 0.05]
    box_half_z: [0.02, 0.15]
    near_fraction: 0.5   # placed within near_radius (table plane) of a point the robot passes
    near_radius: 0.15
  train:
    full: {steps: 4000, batch_size: 256, lr: 2.0e-3, weight_decay: 1.0e-5, ema_decay: 0.995, warmup: 100, seed: 0}
    quick: {steps: 400, batch_size: 128, lr: 2.0e-3, weight_decay: 1.0e-5, ema_decay: 0.99, warmup: 20, seed: 0}

# pi: the bimanual policy of the skill's segment (the insertion's, the handoff's).
policy:
  # the order of the object clouds in the observation: the skill folder's skill.yaml
  # (policy_objects)
  model:
    head: diffusion        # or regression (deterministic, same interface)
    action_dim: 14
    proprio_dim: 14
    obs_history: 2
    horizon: 16
    execute: 8
    n_objects: 2           # replaced by the number of the skill's policy_objects (fit_policy)
    cloud_points: 64
    pointnet: [64, 128]
    feature_dim: 128
    unet_channels: [48, 96]
    kernel: 5
    step_dim: 64
    regression_hidden: 512
    diffusion: {steps: 100, schedule: cosine, clip_sample: 1.0, prediction: sample}   # predicts the clean chunk
    sampling: {method: ddim, steps: 10, eta: 0.0}
  train:
    full: {steps: 6000, batch_size: 64, lr: 1.0e-3, weight_decay: 1.0e-6, ema_decay: 0.995, warmup: 200, seed: 0}
    quick: {steps: 300, batch_size: 32, lr: 1.0e-3, weight_decay: 1.0e-6, ema_decay: 0.99, warmup: 20, seed: 0}
  # Training augmentation (a skill's skill.yaml policy_augment overrides it): proprio_noise, the
  # std (rad; gripper 0..1) of one offset added to a window's joints (svip.learning.policy_data).
  augment: {proprio_noise: 0.0}
