"""The end-to-end baselines of Table I: Diffusion Policy (`dp`) and ACT (`act`), trained on
whole demonstration episodes (start pose to insertion) and run closed-loop from the setup's
start for the whole episode, through the same evaluation harness and seeds as SViP.

- settings: config/baselines.yaml;
- episodes: the dataset of whole demonstration episodes;
- normalization, cloud_tokens, act, diffusion_policy: the models;
- runners: stepping a model at the control rate (chunks, temporal ensembling);
- training: `svip train --baseline NAME`, checkpoints with manifests;
- checkpoints: loading a trained baseline (clear errors naming the training command);
- agent: a baseline as an evaluation agent (`svip eval --agent NAME`).
"""

BASELINES = ("dp", "act")
