"""SE(3) equivariance of the object-centric trajectory generator, layer by layer up to the
sampled trajectories, and the 6-D rotation representation (float64, random weights).

The generator is conditioned on the cloud and the world-up direction u: a rigid transform T
acting on both transforms the samples by T; a rotation about u (and a translation) acting on
the cloud alone does too, since it leaves u unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from svip.learning.generators import (
    QGenerator,
    SamplingConfig,
    TauGenerator,
    TauGeneratorConfig,
)
from svip.learning.joint_sampler import JointSampler
from svip.learning.pointcloud_encoder import EncoderConfig, VNPointCloudEncoder
from svip.learning.rotation6d import (
    matrix_to_6d,
    pose_from_9d,
    pose_to_9d,
    poses_to_vectors,
    rotation_6d_to_matrix,
    vectors_to_poses,
)
from svip.learning.vector_neurons import (
    VNConv1d,
    VNInvariant,
    VNLayerNorm,
    VNLeakyReLU,
    VNLinear,
    VNMaxPool,
    rotate,
    vn_mean_pool,
)
from svip.learning.vn_unet import TrajectoryModelConfig

TOL = 1e-9


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(autouse=True)
def _seed() -> None:
    torch.manual_seed(0)


UP = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)


def random_rotation(seed: int) -> torch.Tensor:
    return torch.tensor(Rotation.random(random_state=seed).as_matrix(), dtype=torch.float64)


def rotation_about(axis: torch.Tensor, angle: float) -> torch.Tensor:
    rotvec = (axis / torch.linalg.norm(axis) * angle).numpy()
    return torch.tensor(Rotation.from_rotvec(rotvec).as_matrix(), dtype=torch.float64)


def close(a: torch.Tensor, b: torch.Tensor, rel: float = 1e-6) -> bool:
    """max |a - b| within rel times max(1, max |b|)."""
    a, b = a.detach(), b.detach()
    return bool((a - b).abs().max() <= rel * max(1.0, float(b.abs().max())))


def peg_cloud(n: int = 64, seed: int = 0) -> torch.Tensor:
    """A box-shaped cloud like the peg's (half extents 6 x 1 x 1 cm), off the origin."""
    g = torch.Generator().manual_seed(seed)
    local = (torch.rand(n, 3, generator=g, dtype=torch.float64) * 2 - 1) * torch.tensor(
        [0.06, 0.01, 0.01], dtype=torch.float64
    )
    return local + torch.tensor([0.15, 0.5, 0.01], dtype=torch.float64)


# -- rotation6d -----------------------------------------------------------------------------
def test_rotation6d_round_trips_numpy_and_torch() -> None:
    rots = Rotation.random(50, random_state=1).as_matrix()
    np.testing.assert_allclose(rotation_6d_to_matrix(matrix_to_6d(rots)), rots, atol=1e-12)
    t = torch.tensor(rots)
    assert close(rotation_6d_to_matrix(matrix_to_6d(t)), t, 1e-12)
    trans = np.random.default_rng(0).normal(size=(50, 3))
    r, p = pose_from_9d(pose_to_9d(rots, trans))
    np.testing.assert_allclose(r, rots, atol=1e-12)
    np.testing.assert_allclose(p, trans)
    r2, p2 = vectors_to_poses(poses_to_vectors(t, torch.tensor(trans)))
    assert close(r2, t, 1e-12) and close(p2, torch.tensor(trans), 1e-12)


def test_gram_schmidt_gives_a_rotation_for_any_6d_input() -> None:
    d6 = np.random.default_rng(2).normal(size=(100, 6))
    r = rotation_6d_to_matrix(d6)
    np.testing.assert_allclose(
        r @ np.swapaxes(r, 1, 2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)
    # the first column keeps the direction of the first 3-vector
    np.testing.assert_allclose(
        r[:, :, 0], d6[:, :3] / np.linalg.norm(d6[:, :3], axis=1, keepdims=True)
    )
    with pytest.raises(ValueError, match="trailing shape"):
        rotation_6d_to_matrix(np.zeros((4, 5)))


# -- VN layers ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "layer",
    [VNLinear(5, 7), VNLeakyReLU(5), VNLeakyReLU(5, shared_direction=True), VNLayerNorm(5)],
    ids=["linear", "leaky_relu", "leaky_relu_shared", "layer_norm"],
)
def test_vn_layers_are_rotation_equivariant(layer: torch.nn.Module) -> None:
    layer = layer.double()
    x = torch.randn(4, 5, 3, 11, dtype=torch.float64)
    r = random_rotation(3)
    y = layer(x)
    assert close(layer(rotate(x, r)), rotate(y, r), TOL)
    assert not close(y, rotate(y, r), 1e-3)  # the test would notice an invariant layer


def test_vn_pooling_conv_and_invariant_layer() -> None:
    x = torch.randn(3, 6, 3, 16, dtype=torch.float64)
    r = random_rotation(4)
    pool = VNMaxPool(6).double()
    assert close(pool(rotate(x, r)), rotate(pool(x), r), TOL)
    assert close(vn_mean_pool(rotate(x, r)), rotate(vn_mean_pool(x), r), TOL)
    conv = VNConv1d(6, 4, kernel=3, stride=2).double()
    assert conv(x).shape == (3, 4, 3, 8)
    assert close(conv(rotate(x, r)), rotate(conv(x), r), TOL)
    inv = VNInvariant(6).double()
    assert inv(x).shape == (3, 18, 16)
    assert close(inv(rotate(x, r)), inv(x), TOL)
    with pytest.raises(ValueError, match=r"\(B, 6, 3"):
        pool(torch.zeros(3, 5, 3, 16, dtype=torch.float64))


def test_point_cloud_encoder_is_se3_equivariant_in_cloud_and_up() -> None:
    enc = VNPointCloudEncoder(EncoderConfig()).double()
    cloud = torch.stack([peg_cloud(seed=0), peg_cloud(seed=1)])
    r, t = random_rotation(5), torch.tensor([0.2, -0.4, 0.3], dtype=torch.float64)
    a = enc(cloud, UP)
    b = enc(cloud @ r.T + t, UP @ r.T)
    assert close(b.centroid, a.centroid @ r.T + t, TOL)
    assert close(b.vectors, rotate(a.vectors, r), TOL)
    assert close(b.invariant, a.invariant, TOL)
    assert a.vectors.shape == (2, 16, 3) and a.invariant.shape == (2, 64)
    # a rotation about up moves the cloud alone; up itself tells the top from the bottom
    yaw = rotation_about(UP, 0.8)
    c = enc(cloud @ yaw.T + t, UP)
    assert close(c.vectors, rotate(a.vectors, yaw), TOL) and close(c.invariant, a.invariant, TOL)
    # a cloud denser on its top face (as a top camera sees it) is not the same upside down
    top = cloud.clone()
    top[:, ::2, 2] = top[:, :, 2].max()
    flip = enc(top, -UP).invariant - enc(top, UP).invariant
    assert flip.abs().max() > 1e3 * TOL  # far above the equivariance error
    with pytest.raises(ValueError, match="NaN"):
        enc(torch.full((1, 20, 3), float("nan"), dtype=torch.float64), UP)
    with pytest.raises(ValueError, match="pass up"):
        enc(cloud)
    with pytest.raises(ValueError, match="non-zero"):
        enc(cloud, torch.zeros(3, dtype=torch.float64))


def test_encoder_without_up_input_is_equivariant_in_the_cloud_alone() -> None:
    enc = VNPointCloudEncoder(EncoderConfig(up=0)).double()
    cloud = peg_cloud().unsqueeze(0)
    r, t = random_rotation(15), torch.tensor([0.1, 0.0, 0.2], dtype=torch.float64)
    assert close(enc(cloud @ r.T + t).invariant, enc(cloud).invariant, TOL)
    with pytest.raises(ValueError, match="no up direction"):
        enc(cloud, UP)
    assert EncoderConfig.from_dict({"knn": 8}).up == 0  # checkpoints from before the up input


# -- noise predictor and sampler ------------------------------------------------------------
def tau_generator() -> TauGenerator:
    cfg = TauGeneratorConfig(model=TrajectoryModelConfig(horizon=12))
    gen = TauGenerator(cfg).double()
    gen.net.position_scale.fill_(0.05)
    gen.net.encoder.cloud_scale.fill_(30.0)
    return gen.eval()


def test_vn_unet_noise_prediction_is_equivariant() -> None:
    gen = tau_generator()
    cloud = peg_cloud().unsqueeze(0).repeat(2, 1, 1)
    x = torch.randn(2, 3, 3, 12, dtype=torch.float64)
    k = torch.tensor([3, 70])
    r, t = random_rotation(6), torch.tensor([0.5, 0.1, -0.2], dtype=torch.float64)
    eps = gen.net(x, k, (cloud, UP))
    assert eps.shape == x.shape
    assert close(gen.net(rotate(x, r), k, (cloud @ r.T + t, UP @ r.T)), rotate(eps, r), TOL)


@pytest.mark.parametrize("method", ["ddim", "ddpm"])
def test_sampled_trajectories_follow_a_rigid_transform_of_cloud_and_up(method: str) -> None:
    gen = tau_generator()
    cloud = peg_cloud(100)  # more than cloud_points: the seeded subset is part of the draw
    r, t = random_rotation(7), torch.tensor([-0.3, 0.6, 0.25], dtype=torch.float64)
    sampling = SamplingConfig(method, 10 if method == "ddim" else None, 1.0)
    a = gen.sample(cloud, 5, torch.Generator().manual_seed(11), sampling, up=UP)
    b = gen.sample(
        cloud @ r.T + t, 5, torch.Generator().manual_seed(11), sampling, noise_rotation=r,
        up=UP @ r.T,
    )  # fmt: skip
    assert a.positions.shape == (5, 12, 3) and a.rotations.shape == (5, 12, 3, 3)
    assert close(b.positions, a.positions @ r.T + t)
    assert close(b.rotations, r @ a.rotations)
    # rotations are proper; the output does depend on the cloud's pose
    eye = torch.eye(3, dtype=torch.float64).expand(5, 12, 3, 3)
    assert close(a.rotations @ a.rotations.transpose(-1, -2), eye, 1e-12)
    c = gen.sample(cloud @ r.T + t, 5, torch.Generator().manual_seed(11), sampling, up=UP @ r.T)
    assert not close(c.positions, a.positions @ r.T + t, 1e-3)
    # the cloud alone transformed (up kept): no longer the transformed samples
    d = gen.sample(
        cloud @ r.T + t, 5, torch.Generator().manual_seed(11), sampling, noise_rotation=r, up=UP
    )
    assert not close(d.positions, a.positions @ r.T + t, 1e-3)


def test_a_rotation_about_up_of_the_cloud_alone_transforms_the_samples() -> None:
    gen = tau_generator()
    cloud = peg_cloud(100)
    sampling = SamplingConfig("ddim", 10, 1.0)
    a = gen.sample(cloud, 4, torch.Generator().manual_seed(3), sampling)  # up: world_up (+z)
    for angle, seed in ((0.7, 3), (-2.5, 3)):
        r = rotation_about(UP, angle)
        t = torch.tensor([0.2, -0.1, 0.05], dtype=torch.float64)
        b = gen.sample(cloud @ r.T + t, 4, torch.Generator().manual_seed(seed), sampling, r)
        assert close(b.positions, a.positions @ r.T + t)
        assert close(b.rotations, r @ a.rotations)
    # other up directions, other samples: the generator does use it
    flipped = gen.sample(cloud, 4, torch.Generator().manual_seed(3), sampling, up=-UP)
    assert not close(flipped.positions, a.positions, 1e-3)


def test_joint_sampler_is_reproducible_and_equivariant_per_object() -> None:
    torch.manual_seed(1)
    q_model = QGenerator().double().eval()
    taus = [tau_generator(), tau_generator()]
    sampler = JointSampler(q_model, taus)
    peg, socket = (
        peg_cloud(seed=0),
        peg_cloud(seed=1) - torch.tensor([0.3, 0, 0], dtype=torch.float64),
    )
    a = sampler.sample([peg, socket], 4, torch.Generator().manual_seed(5))
    again = sampler.sample([peg, socket], 4, torch.Generator().manual_seed(5))
    other = sampler.sample([peg, socket], 4, torch.Generator().manual_seed(6))
    assert a.q.shape == (4, 24) and len(a.taus) == 2
    assert torch.equal(a.q, again.q) and torch.equal(a.taus[1].positions, again.taus[1].positions)
    assert not close(a.q, other.q, 1e-3)
    r, t = random_rotation(8), torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64)
    b = sampler.sample(
        [peg @ r.T + t, socket], 4, torch.Generator().manual_seed(5), noise_rotations=[r, None],
        ups=[UP @ r.T, None],
    )  # fmt: skip
    assert close(b.taus[0].positions, a.taus[0].positions @ r.T + t)
    assert close(b.taus[0].rotations, r @ a.taus[0].rotations)
    assert close(b.taus[1].positions, a.taus[1].positions, 1e-12)  # untouched object
    assert close(b.q, a.q, 1e-12)  # q is independent of the clouds
    with pytest.raises(ValueError, match="2 trajectory models"):
        sampler.sample([peg], 4)


def test_joint_sampling_of_one_variable_is_that_generator_sampling() -> None:
    torch.manual_seed(2)
    q_model = QGenerator().double().eval()
    tau = tau_generator()
    cloud = peg_cloud()
    q_joint = JointSampler(q_model, []).sample([], 3, torch.Generator().manual_seed(9)).q
    q_alone = q_model.sample(3, torch.Generator().manual_seed(9))
    assert close(q_joint, q_alone, 1e-10)
    tau_joint = JointSampler(None, [tau]).sample([cloud], 3, torch.Generator().manual_seed(9))
    tau_alone = tau.sample(cloud, 3, torch.Generator().manual_seed(9))
    assert tau_joint.q is None
    # the joint chain works on noise estimates derived from the x_0 prediction: same result
    assert close(tau_joint.taus[0].positions, tau_alone.positions, 1e-6)
    assert close(tau_joint.taus[0].rotations, tau_alone.rotations, 1e-6)


def test_configs_saved_before_the_up_input_and_cross_products_rebuild_the_same_model() -> None:
    """A checkpoint config without encoder.up and unet.cross (saved before they existed)
    rebuilds the model it was: no up input, no cross products, the same weights fit."""
    model = TrajectoryModelConfig.from_dict({"encoder": {"up": 0}, "unet": {"cross": 0}})
    old = TauGenerator(TauGeneratorConfig(model=model))
    raw = old.config_dict()
    del raw["model"]["encoder"]["up"], raw["model"]["unet"]["cross"], raw["world_up"]
    rebuilt = TauGenerator.from_config_dict(raw)
    assert not rebuilt.uses_up and rebuilt.config.model.unet.cross == 0
    rebuilt.load_state_dict(old.state_dict())  # strict: the same parameters
    new = TauGenerator()
    assert new.uses_up and new.config.model.unet.cross > 0
    assert set(new.state_dict()) > set(old.state_dict())
    with pytest.raises(ValueError, match="without the up input"):
        rebuilt.sample(peg_cloud().float(), 1, up=UP)
