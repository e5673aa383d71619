"""The feasibility validator: its data set against direct FCL queries, a small MLP that learns
delta better than a constant, and the SafeBiOp verdicts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from svip.cell.scene import build_model
from svip.collision import CollisionWorld, Shape
from svip.learning.fitting import evaluate_validator, fit_validator
from svip.learning.validator import (
    FeasibilityValidator,
    Obstacle,
    ValidatorConfig,
    check_feasibility,
    safe_biop,
    start_configuration,
)
from svip.learning.validator_dataset import (
    HeldObject,
    ObstacleSampler,
    ObstacleSamplerConfig,
    SkillTrajectory,
    build_validator_dataset,
    kept_steps,
)

ARM_START = np.array([0, -0.96, 1.16, 0, -0.3, 0])
START = np.concatenate([ARM_START, [1.0], ARM_START, [1.0]])
# near the meet point: both shoulders forward, elbows down, waists turned toward the middle
MEET = START + np.array([0.25, 0.45, -0.35, 0, 0.3, 0, -0.8, -0.25, 0.45, -0.35, 0, 0.3, 0, -0.8])


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread():
    """One intra-op thread: as fast for these small models, and immune to the slow-down of
    spinning worker threads when the two cores are shared with other jobs."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def world() -> CollisionWorld:
    return CollisionWorld(build_model())


def skill_trajectories(world: CollisionWorld, n: int, seed: int = 0) -> list[SkillTrajectory]:
    """Joint-space moves from perturbed start poses toward the meet pose, the right arm
    holding a peg-like bar under its gripper."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        start = START + rng.normal(0.0, 0.08, 14) * (np.arange(14) % 7 != 6)
        end = MEET + rng.normal(0.0, 0.08, 14) * (np.arange(14) % 7 != 6)
        q = start + np.linspace(0, 1, 60)[:, None] * (end - start)
        world.robot.set_configuration(q[0])
        pos, rot = world.robot.body_pose("vx300s_right/gripper_link")
        bar = Shape("box", (0.01, 0.01, 0.05), pos - np.array([0.0, 0.0, 0.07]), rot)
        out.append(SkillTrajectory(q, (HeldObject("right", bar),)))
    return out


SAMPLER = ObstacleSampler(ObstacleSamplerConfig(x=(-0.3, 0.3), y=(0.25, 0.75)))


def test_dataset_delta_agrees_with_direct_fcl_queries(world: CollisionWorld) -> None:
    trajs = skill_trajectories(world, 3, seed=1)
    data = build_validator_dataset(world, trajs, SAMPLER, 6, stride=5, seed=2, progress=False)
    assert len(data) == 18 and data.inputs().shape == (18, 22)
    assert not world.attachments  # held objects are detached again
    rng = np.random.default_rng(2)  # the same obstacles, drawn again
    for i, traj in enumerate(trajs):
        world.set_obstacle(f"held/{traj.held[0].arm}", traj.held[0].shape)
        world.attach("right", "held/right", traj.q[0])
        for j in range(6):
            shape = SAMPLER(rng)
            world.set_obstacle("probe", shape)
            direct = min(world.distance(traj.q[t], "probe") for t in kept_steps(len(traj.q), 5))
            row = 6 * i + j
            np.testing.assert_allclose(data.delta[row], direct, atol=1e-9)
            np.testing.assert_allclose(data.positions[row], shape.position)
            np.testing.assert_allclose(data.features[row], shape.feature)
            np.testing.assert_allclose(data.q[row], traj.q[0])
        world.detach("right")
    world.remove_obstacle("probe")
    assert np.any(data.delta == 0.0) or np.min(data.delta) < 0.1  # some obstacles come close
    assert kept_steps(12, 5) == [0, 5, 10, 11] and kept_steps(11, 5) == [0, 5, 10]


def test_small_mlp_beats_a_constant_on_held_out_trajectories(world: CollisionWorld) -> None:
    torch.manual_seed(0)
    data = build_validator_dataset(
        world, skill_trajectories(world, 16, seed=3), SAMPLER, 30, stride=6, seed=4, progress=False
    )
    train_set, held_out = data.split_by_trajectory(0.25, seed=0)
    assert set(train_set.trajectory).isdisjoint(held_out.trajectory)
    section = {
        "model": {"q_dim": 14, "hidden": 64, "layers": 2, "delta_clip": 0.3},
        "train": {"full": {"steps": 600, "batch_size": 128, "lr": 3e-3, "warmup": 20}},
    }
    fitted = fit_validator(train_set, section, progress=False)
    metrics = evaluate_validator(fitted.model, held_out, margin=0.03)
    assert metrics["cases"] == len(held_out) == 120
    assert metrics["mae"] < 0.6 * metrics["mae_constant"], metrics
    assert 0.0 <= metrics["precision_unsafe"] <= 1.0 and 0.0 <= metrics["recall_unsafe"] <= 1.0


def linear_validator(weight_on: int, scale: float, bias: float) -> FeasibilityValidator:
    """A validator predicting delta = clip * (scale * input[weight_on] + bias) (identity
    normalization): a known function to check the verdict logic."""
    model = FeasibilityValidator(ValidatorConfig(q_dim=12, layers=0, delta_clip=1.0))
    with torch.no_grad():
        model.net[0].weight.zero_()
        model.net[0].weight[0, weight_on] = scale
        model.net[0].bias.fill_(bias)
    return model.eval()


def test_safe_biop_holds_only_when_every_obstacle_clears_the_margin() -> None:
    model = linear_validator(weight_on=12, scale=1.0, bias=0.0)  # delta = obstacle x
    q_l, q_r = ARM_START, np.concatenate([ARM_START, [0.5]])  # grippers are dropped for q_dim 12
    far = Obstacle(np.array([0.2, 0.5, 0.1]), np.array([0, 1, 0.02, 0.15, 0]))
    near = Obstacle(np.array([0.01, 0.5, 0.1]), np.array([0, 1, 0.02, 0.15, 0]))
    assert safe_biop(model, q_l, q_r, [far], margin=0.05)
    assert not safe_biop(model, q_l, q_r, [far, near], margin=0.05)
    assert safe_biop(model, q_l, q_r, [], margin=0.05)  # nothing on the table
    pole = Shape("cylinder", (0.02, 0.15), np.array([0.03, 0.5, 0.15]), np.eye(3))
    assert safe_biop(model, q_l, q_r, [pole], margin=0.02)
    assert not safe_biop(model, q_l, q_r, [pole], margin=0.04)
    deltas, safe = check_feasibility(model, np.stack([START[:12]] * 3), [far, near], 0.05)
    assert deltas.shape == (3, 2) and np.allclose(deltas[:, 0], 0.2) and not safe.any()
    with pytest.raises(ValueError, match="6 joints"):
        safe_biop(model, q_l[:5], q_r, [far], 0.05)
    with pytest.raises(ValueError, match="7 per arm"):
        start_configuration(q_l, q_r, 14)
    with pytest.raises(ValueError, match="NaN"):
        Obstacle(np.array([np.nan, 0, 0]), np.zeros(5))


def test_obstacle_sampler_draws_standing_shapes_in_its_region() -> None:
    rng = np.random.default_rng(0)
    shapes = [SAMPLER(rng) for _ in range(200)]
    assert {s.kind for s in shapes} == {"cylinder", "box"}
    for s in shapes:
        half_height = s.size[1] if s.kind == "cylinder" else s.size[2]
        assert s.position[2] == pytest.approx(half_height)  # standing on the table
        assert -0.3 <= s.position[0] <= 0.3 and 0.25 <= s.position[1] <= 0.75
    with pytest.raises(ValueError, match="unknown key"):
        ObstacleSamplerConfig.from_dict({"radius": [0, 1]})
