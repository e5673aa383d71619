# The end-to-end baselines of Table I (docs/evaluation.md): Diffusion Policy and ACT trained on
# the same 50 demonstrations, end to end, read by svip.baselines.settings. Trained with
# `svip train --baseline dp|act` (--quick: the short runs), evaluated with
# `svip eval --agent dp|act --setup S`. Both take what SViP's insertion policy takes, over the
# whole demonstration (start pose to the end of the insertion): the 14 joint positions and the
# perceived, segmented clouds of peg and socket (re-perceived from the recorded top-camera
# frames at 10 Hz, held between frames), and output the commanded 14-number action.
# Sized for one torch thread on two shared cores: each full run within ~25 minutes.

demos: data/demos                # rosbag2 episodes (svip demos); every episode in its index
out: config/baselines            # <out>/<name>/<name>.pt, its manifest, manifest.json, loss PNG

data:
  objects: [peg, socket]         # order of the object clouds in the observation
  start_step: 1                  # first step of an episode (its observation is step 0's joints)
  stored_points: 128             # each step's clouds resampled to this many points
  seed: 0                        # cloud resampling (plus the episode's seed)

episode:
  # The episode limit is every agent's one (evaluation.yaml's referee.episode_limit_s).
  camera_period_steps: 5         # perception at 10 Hz, as the recorded frames and the executive

# The validation success curve (svip.baselines.validation): every `every` training steps and
# after the last, the model as it would be saved then (DP: the EMA's weights) runs, as
# `svip eval --agent NAME --perception P` runs it, on each setup and seed below; the success per
# setup goes into the manifest beside the training loss. Development seeds only (< 100000).
# Each trial costs up to the 60 s episode (a failed one all of it, ~1-2 min on a loaded core),
# so few seeds and few points; --quick (CI) rolls nothing out.
validation:
  full: {every: 4000, setups: [id, xy-ood], seeds: [7000, 7001], perception: realistic}
  quick: {every: 0}

# Diffusion Policy (Chi et al. 2023): the observation (2 steps of joints, the object clouds
# through a PointNet) conditions a 1-D temporal U-Net that denoises a 16-step action chunk;
# 8 actions executed, then a new chunk (receding horizon). The model is SViP's BimanualPolicy
# with its diffusion head (svip.learning.policy), here trained on whole episodes. It predicts
# the clean chunk ("sample", an option of Diffusion Policy; see policy.py for why).
dp:
  model:
    head: diffusion
    action_dim: 14
    proprio_dim: 14
    obs_history: 2
    horizon: 16
    execute: 8
    n_objects: 2
    cloud_points: 64
    pointnet: [64, 128]
    feature_dim: 128
    unet_channels: [64, 128]
    kernel: 5
    step_dim: 64
    diffusion: {steps: 100, schedule: cosine, clip_sample: 1.0, prediction: sample}
    sampling: {method: ddim, steps: 10, eta: 0.0}
  # training-time cloud augmentation (svip.baselines.augmentation: which shifts keep the
  # labels right; keys jitter_m, dropout, shift_xy_m, shift_z_m). Off: the checkpoint is
  # trained without. Tried (docs/decisions.md): jitter 0.002 (the depth noise, 2.3 mm at the
  # top camera), dropout 0.3 (a mask eroded or cut by an arm), shift_xy 0.005 (the grasp's
  # slack), none vertical; on the same dev seeds no better than without.
  augment: {}
  train:
    full: {steps: 8000, batch_size: 64, lr: 1.0e-3, weight_decay: 1.0e-6, ema_decay: 0.995, warmup: 200, seed: 0}
    quick: {steps: 30, batch_size: 8, lr: 1.0e-3, weight_decay: 1.0e-6, ema_decay: 0.9, warmup: 5, seed: 0}

# ACT (Zhao et al. 2023): a CVAE whose decoder is a small transformer; tokens of the latent
# style variable z, the current joints and one per object cloud (a PointNet per object) pass a
# transformer encoder, `chunk` learned queries a transformer decoder, out come `chunk` actions
# (L1 loss on normalized actions + kl_weight * KL). At training time the CVAE encoder infers z
# from the joints and the demonstrated chunk; at test time z = 0. Execution: temporal
# ensembling (a chunk every step, the actions predicted for the current step averaged with
# weights exp(-ensemble_k * age), oldest first, as ACT) or, with temporal_ensemble false,
# `execute` actions of each chunk.
act:
  model:
    action_dim: 14
    proprio_dim: 14
    n_objects: 2
    cloud_points: 64
    pointnet: [64, 128]
    chunk: 32                    # 0.64 s at 50 Hz (ACT: 100; sized for a CPU)
    d_model: 128
    heads: 4
    encoder_layers: 2
    decoder_layers: 2
    cvae_layers: 2
    feedforward: 256
    dropout: 0.1
    latent_dim: 32
    kl_weight: 10.0
    temporal_ensemble: true
    ensemble_k: 0.01
    execute: 16                  # only without temporal_ensemble
  train:
    full: {steps: 8000, batch_size: 32, lr: 5.0e-4, weight_decay: 1.0e-4, ema_decay: 0.0, warmup: 300, seed: 0}
    quick: {steps: 30, batch_size: 8, lr: 5.0e-4, weight_decay: 1.0e-4, ema_decay: 0.0, warmup: 5, seed: 0}
