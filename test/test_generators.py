"""The switching-condition generators learn from small synthetic data sets through the
fitting entry points: q samples stay near the demonstrated configurations; the trajectory
generator, trained on one orientation of an object, follows the object to new orientations."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from svip.learning.fitting import fit_q_generator, fit_tau_generator, learning_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")


H = 8
LOCAL_POS = np.linspace([0.045, 0.0, 0.15], [0.045, 0.0, 0.05], H)  # down onto the knob
LOCAL_ROT = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # x down


def knob_cloud(rng: np.random.Generator, n: int = 128) -> np.ndarray:
    """A 12 x 2 x 2 cm bar with a 3 cm cube on top of one end (no rotational symmetry)."""
    m = int(0.7 * n)
    bar = rng.uniform(-1, 1, (m, 3)) * [0.06, 0.01, 0.01]
    knob = rng.uniform(-1, 1, (n - m, 3)) * 0.015 + [0.045, 0.0, 0.025]
    return np.concatenate([bar, knob])


def example(rng: np.random.Generator, rotation: np.ndarray):
    t = np.array([rng.uniform(0.1, 0.2), rng.uniform(0.4, 0.6), 0.01])
    cloud = knob_cloud(rng) @ rotation.T + t
    positions = (LOCAL_POS + rng.normal(0, 0.002, (H, 3))) @ rotation.T + t
    return cloud, positions, np.broadcast_to(rotation @ LOCAL_ROT, (H, 3, 3))


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cos = (np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1) / 2
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_q_generator_samples_lie_on_the_demonstrated_manifold_and_cover_it() -> None:
    """q = b + W z + noise, z uniform on a square: like configurations that vary with two
    placement coordinates."""
    rng = np.random.default_rng(0)
    base, w = rng.uniform(-1, 1, 24), rng.normal(0, 0.3, (24, 2))
    z = rng.uniform(-1, 1, (400, 2))
    q = base + z @ w.T + rng.normal(0, 0.01, (400, 24))
    section = {
        **learning_config()["q_generator"],
        "model": {"dim": 24, "hidden": 96, "blocks": 2, "step_dim": 32},
        "train": {"full": {"steps": 1500, "batch_size": 128, "lr": 3e-3, "warmup": 20}},
    }
    fitted = fit_q_generator(q, section, progress=False)
    samples = fitted.model.sample(300, torch.Generator().manual_seed(0)).numpy()
    z_hat, *_ = np.linalg.lstsq(w, (samples - base).T, rcond=None)
    off_plane = np.linalg.norm(samples - base - z_hat.T @ w.T, axis=1)
    data_off = np.linalg.norm(q - base - z @ w.T, axis=1)  # the noise itself: about 0.05
    assert np.median(off_plane) < 3 * np.median(data_off), (off_plane, data_off)
    lo, hi = np.percentile(z_hat, [5, 95], axis=1)
    # the data's 5th / 95th percentiles are -0.9 / 0.9: covered, not overshot much
    assert np.all((lo > -1.3) & (lo < -0.6) & (hi > 0.6) & (hi < 1.3)), (lo, hi)


@pytest.mark.slow
def test_tau_generator_trained_upright_follows_the_object_to_new_orientations() -> None:
    rng = np.random.default_rng(0)
    data = [example(rng, np.eye(3)) for _ in range(60)]  # always the same orientation
    clouds, positions, rotations = (np.stack(v) for v in zip(*data, strict=True))
    section = learning_config()["tau_generator"]
    section = {
        **section,
        "model": {**section["model"], "horizon": H},
        # 200 steps: measured median errors 6 mm and 1.8 degrees (300 steps: 5 mm, 2.4 degrees)
        "train": {"full": {"steps": 200, "batch_size": 16, "lr": 2e-3, "warmup": 20}},
    }
    model = fit_tau_generator(clouds, positions, rotations, section, progress=False).model
    pos_err, rot_err = [], []
    for i in range(6):
        rotation = Rotation.random(random_state=i).as_matrix()
        cloud, pos, rot = example(rng, rotation)
        up = torch.tensor(rotation[:, 2], dtype=torch.float32)  # world up turned with it
        out = model.sample(
            torch.tensor(cloud, dtype=torch.float32), 8, torch.Generator().manual_seed(i), up=up
        )
        pos_err.append(np.linalg.norm(out.positions.numpy() - pos, axis=-1).mean(1))
        rot_err.append(angle_deg(out.rotations.numpy(), rot).mean(1))
    pos_err, rot_err = np.concatenate(pos_err), np.concatenate(rot_err)
    # untrained, positions would be ~0.1 m and rotations ~120 degrees off
    assert np.median(pos_err) < 0.03, np.median(pos_err)
    assert np.median(rot_err) < 25.0, np.median(rot_err)


def top_face_cloud(rng: np.random.Generator, n: int = 128) -> np.ndarray:
    """The top face of a 12 x 2 cm bar as a top camera sees it: flat, the same cloud upside
    down (a cloud alone cannot say from which side a grasp comes)."""
    return rng.uniform(-1, 1, (n, 3)) * [0.06, 0.01, 0.0005]


TOP_POS = np.linspace([0.0, 0.0, 0.10], [0.0, 0.0, 0.0], H)  # down onto the face's centre


def top_example(rng: np.random.Generator, yaw: float):
    rotation = Rotation.from_euler("z", yaw).as_matrix()
    t = np.array([rng.uniform(0.1, 0.2), rng.uniform(0.4, 0.6), 0.02])
    cloud = top_face_cloud(rng) @ rotation.T + t
    positions = (TOP_POS + rng.normal(0, 0.002, (H, 3))) @ rotation.T + t
    return cloud, positions, np.broadcast_to(rotation @ LOCAL_ROT, (H, 3, 3))


@pytest.mark.slow
def test_tau_generator_with_world_up_grasps_a_flat_cloud_from_above_at_any_yaw() -> None:
    """Trained at one yaw; sampled at other yaws (rotations about up): from above, the
    gripper frame right within the face's own symmetry (pi about the vertical axis, which at
    the face's centre is also a turn of the wrist about the approach axis)."""
    rng = np.random.default_rng(1)
    data = [top_example(rng, 0.0) for _ in range(60)]
    clouds, positions, rotations = (np.stack(v) for v in zip(*data, strict=True))
    section = learning_config()["tau_generator"]
    section = {
        **section,
        "model": {**section["model"], "horizon": H},
        # 300 steps: measured median rotation error 2 degrees at 250 steps, 34 at 150
        "train": {"full": {"steps": 300, "batch_size": 16, "lr": 2e-3, "warmup": 20}},
    }
    model = fit_tau_generator(clouds, positions, rotations, section, progress=False).model
    assert model.uses_up
    turn = Rotation.from_euler("z", np.pi).as_matrix()
    approach, rot_err = [], []
    for i, yaw in enumerate(np.linspace(-2.8, 2.8, 6)):
        cloud, _, rot = top_example(rng, float(yaw))
        out = model.sample(
            torch.tensor(cloud, dtype=torch.float32), 8, torch.Generator().manual_seed(i)
        )
        final_r = out.rotations[:, -1].double().numpy()
        approach.append(final_r[:, 2, 0])  # z of the gripper's x axis: -1 is straight down
        rot_err.append(np.minimum(angle_deg(final_r, rot[-1]), angle_deg(turn @ final_r, rot[-1])))
    approach, rot_err = np.concatenate(approach), np.concatenate(rot_err)
    assert np.mean(approach < -0.8) > 0.9, approach  # from above (not half of them from below)
    assert np.median(rot_err) < 25.0, np.median(rot_err)
