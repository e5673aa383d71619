"""The learned parts of SViP (paper Sections III-B, III-C), in torch, CPU-sized:

- switching-condition generators (DDPM): QGenerator (P(q), MLP), TauGenerator (P(tau_o | C_o),
  SE(3)-equivariant Vector Neuron encoder and U-Net), JointSampler (the combined score, Eq. 2);
- the feasibility validator xi (FeasibilityValidator, safe_biop) and its FCL data set;
- the bimanual visuomotor policy (BimanualPolicy, PolicyRunner);
- training (fitting, training), checkpoints with manifests (checkpoint).

Modules are imported where used (`from svip.learning.generators import TauGenerator`).
"""
