"""The feasibility validator: its data set against direct FCL queries, a small MLP that learns
delta better than a constant, and the SafeBiOp verdicts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from svip.action_layout import ARM_JOINT_INDICES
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
    moved_trajectories,
    nearest_trajectories,
)

ARM_START = np.array([0, -0.96, 1.16, 0, -0.3, 0])
START = np.concatenate([ARM_START, [1.0], ARM_START, [1.0]])
# near the meet point: both shoulders forward, elbows down, waists turned toward the middle
MEET = START + np.array([0.25, 0.45, -0.35, 0, 0.3, 0, -0.8, -0.25, 0.45, -0.35, 0, 0.3, 0, -0.8])


pytestmark = pytest.mark.usefixtures("one_torch_thread")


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


class FixedObstacles:
    """An obstacle source that hands out the given shapes in turn (hand-made cases)."""

    def __init__(self, shapes: list[Shape]) -> None:
        self.shapes, self.calls = list(shapes), 0

    def __call__(self, rng: np.random.Generator, near: np.ndarray | None = None) -> Shape:
        shape = self.shapes[self.calls % len(self.shapes)]
        self.calls += 1
        return shape


def swept_fcl(world: CollisionWorld, traj: SkillTrajectory, shape: Shape, stride: int) -> float:
    """min over the kept steps of world.distance, the held objects attached where measured."""
    for held in traj.held:
        world.set_obstacle(f"held/{held.arm}", held.shape)
        world.attach(held.arm, f"held/{held.arm}", traj.held_q)
    world.set_obstacle("probe", shape)
    try:
        return min(world.distance(traj.q[t], "probe") for t in kept_steps(len(traj.q), stride))
    finally:
        for held in traj.held:
            world.detach(held.arm)
        world.remove_obstacle("probe")


def test_labels_are_fcl_distances_over_the_trajectory_moved_to_the_start(world) -> None:
    """A pole standing under the left gripper's end point on the moved trajectory is touched
    (delta 0), though the recorded trajectory passes it by; a pole at the table's far corner is
    far; every label is FCL's distance over the moved trajectory."""
    recorded = skill_trajectories(world, 1, seed=5)[0]
    start = recorded.q[0, ARM_JOINT_INDICES] + np.r_[0.5, np.zeros(11)]  # left waist
    (moved,) = moved_trajectories(start[None], [recorded])
    np.testing.assert_allclose(moved.q[0, ARM_JOINT_INDICES], start)
    np.testing.assert_allclose(moved.q[:, [6, 13]], recorded.q[:, [6, 13]])  # grippers as recorded
    np.testing.assert_allclose(moved.q[-1] - recorded.q[-1], moved.q[0] - recorded.q[0])
    world.robot.set_configuration(moved.q[-1])
    tip, _ = world.robot.body_pose("vx300s_left/gripper_link")
    touching = Shape(
        "cylinder", (0.02, tip[2] / 2), np.array([tip[0], tip[1], tip[2] / 2]), np.eye(3)
    )
    far = Shape("cylinder", (0.02, 0.15), np.array([0.25, 0.75, 0.15]), np.eye(3))
    source = FixedObstacles([touching, far])
    data = build_validator_dataset(
        world, [moved, recorded], source, 2, stride=5, seed=0, progress=False
    )
    assert data.delta[0] == 0.0  # the moved trajectory runs into it ...
    assert swept_fcl(world, recorded, touching, 5) > 0.04  # ... the recorded one passes it by
    assert data.delta[1] > 0.1
    for row, traj in zip(range(4), [moved, moved, recorded, recorded], strict=True):
        shape = [touching, far][row % 2]
        assert data.delta[row] == pytest.approx(swept_fcl(world, traj, shape, 5), abs=1e-9)
        np.testing.assert_allclose(data.q[row], traj.q[0])
    assert not world.attachments


def test_each_start_takes_the_nearest_demonstration(world) -> None:
    trajs = skill_trajectories(world, 3, seed=6)
    own = np.stack([t.q[0, ARM_JOINT_INDICES] for t in trajs])
    starts = own[[2, 0, 1]] + 1e-3
    assert list(nearest_trajectories(starts, trajs)) == [2, 0, 1]
    moved = moved_trajectories(starts, trajs)
    assert moved[0].held == trajs[2].held and moved[0].held_q is trajs[2].held_q
    with pytest.raises(ValueError, match="12 finite arm joints"):
        trajs[0].moved_to(np.zeros(14))
    with pytest.raises(ValueError, match=r"\(N, 12\)"):
        nearest_trajectories(np.zeros((2, 14)), trajs)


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
    with pytest.raises(ValueError, match="near_fraction"):
        ObstacleSamplerConfig(near_fraction=1.5)
    with pytest.raises(ValueError, match="kinds"):
        ObstacleSamplerConfig(kinds=("pole", "cone"))


def test_the_near_share_stands_beside_the_robots_path() -> None:
    config = ObstacleSamplerConfig(kinds=("pole",), near_fraction=1.0, near_radius=0.05)
    sampler, rng = ObstacleSampler(config), np.random.default_rng(1)
    path = np.array(
        [[0.0, 0.5, 0.2], [0.05, 0.45, 0.25], [0.9, 0.5, 0.2]]
    )  # the last: off the table
    poles = [sampler(rng, path) for _ in range(100)]
    for pole in poles:
        gaps = np.linalg.norm(path[:2, :2] - pole.position[:2], axis=1)
        assert gaps.min() <= 0.05 + 1e-12
        assert 0.02 <= pole.size[0] <= 0.03 and 0.14 <= pole.size[1] <= 0.17  # the unsafe pole
    assert len({tuple(p.position[:2]) for p in poles}) == 100


def test_the_shipped_validator_on_held_out_labelled_cases() -> None:
    """The shipped checkpoint, through the planner's interface (biop_distance at 12-joint
    starts), on held-out cases that `svip train` labelled with FCL and wrote beside it: every
    unsafe case (FCL distance at most the planner's margin) is called unsafe, and nine in ten of
    the safe ones 5 mm or more beyond the margin are called safe (an error there only moves an
    object that could have stayed)."""
    from svip.config import load_yaml
    from svip.learning.skill_models import LearnedSkillModels
    from svip.skills.registry import find_skills

    folder = find_skills().get("insert").models_dir
    models = LearnedSkillModels.load(folder)
    cases = np.load(folder / "validator_held_out.npz")
    margin = float(load_yaml("planner.yaml")["streams"]["safety_margin_m"])
    assert float(cases["margin"]) == margin
    truth = cases["delta"]
    assert np.sum(truth <= margin) >= 10 and np.sum(truth > margin) >= 10  # both sides
    predicted = np.array([
        models.biop_distance("insert", q[ARM_JOINT_INDICES][None], p, f)[0]
        for q, p, f in zip(cases["q"], cases["positions"], cases["features"], strict=True)
    ])  # fmt: skip
    assert np.all(predicted[truth <= margin] <= margin)
    clearly_safe = truth >= margin + 0.005
    assert np.mean(predicted[clearly_safe] > margin) >= 0.9
    assert np.mean(np.abs(np.minimum(predicted, 0.3) - np.minimum(truth, 0.3))) < 0.01
