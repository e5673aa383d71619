"""Graph test: the switching-condition and feasibility services (svip_policy) as separate
processes started by `svip launch`. The switching conditions come from a fresh
`svip train --quick` (q and tau parts) on a small synthetic skill dataset written here; the
validator is a tiny model fitted here (the 12 joints of the srv)."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import ROOT, call_service, launched
from scipy.spatial.transform import Rotation

from svip.learning.checkpoint import load_model, make_manifest, save_checkpoint
from svip.learning.fitting import fit_validator, learning_config
from svip.learning.validator_dataset import ValidatorDataset
from svip.scene_graph.dataset import SkillDataset
from svip.scene_graph.decision_variables import BimanualVariables, PickVariables
from svip_msgs.srv import CheckFeasibility, GetSwitchingCondition
from svip_ros import conversions as conv

pytestmark = pytest.mark.graph

HORIZON = 16
START = [0.0, -0.96, 1.16, 0.0, -0.3, 0.0]


def tiny(section: dict, steps: int) -> dict:
    """A learning.yaml section with a few quick training steps."""
    section = copy.deepcopy(section)
    section["train"]["quick"].update(steps=steps, warmup=2)
    return section


def synthetic_grasps(rng: np.random.Generator, n: int):
    """Box clouds around the origin and gripper approaches towards their centre."""
    clouds = rng.uniform(-1, 1, (n, 96, 3)) * [0.06, 0.01, 0.01]
    t = np.linspace(1.0, 0.0, HORIZON)[None, :, None]
    top = rng.normal(0, 0.01, (n, 1, 3)) + np.array([0.0, 0.0, 0.08])
    positions = clouds.mean(1, keepdims=True) + t * top
    yaw = Rotation.from_euler("z", rng.uniform(-0.3, 0.3, (n, 1))).as_matrix()
    rotations = np.repeat(yaw[:, None], HORIZON, axis=1)
    return clouds, positions, rotations


def synthetic_pick(demo: str, arm: str, obj: str, cloud, positions, rotations) -> PickVariables:
    quats = Rotation.from_matrix(rotations).as_quat(scalar_first=True)  # (w, x, y, z)
    poses = np.concatenate([positions, quats], axis=1)
    times = np.linspace(0.0, 1.0, HORIZON)
    identity = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    return PickVariables(
        demo, arm, obj, (0, HORIZON), times, poses, poses, poses[-1], identity, cloud
    )


def synthetic_skill_dataset(rng: np.random.Generator, n: int) -> SkillDataset:
    """n demonstrations of the insertion, each with a pick of the peg (right) and of the
    socket (left): box clouds, top-down approaches to their centres, and q near START."""
    data = SkillDataset()
    clouds, positions, rotations = synthetic_grasps(rng, 2 * n)
    for i in range(n):
        demo = f"episode_{i:04d}"
        picks = [
            synthetic_pick(demo, arm, obj, clouds[k], positions[k], rotations[k])
            for k, arm, obj in ((2 * i, "right", "peg"), (2 * i + 1, "left", "socket"))
        ]
        q = np.array(START * 4) + rng.normal(0, 0.05, 24)
        biop = BimanualVariables(
            demo, "insert", ("left", "right"), ("peg", "socket"), (0, 10), (10, 20), (20, 30),
            (0.0, 0.2, 0.4, 0.6), q[:12], q[12:], np.tile(q[:12], (10, 1)), True, {},
        )  # fmt: skip
        data.add(demo, ["pick", "pick", "insert"], picks, [biop])
    return data


def svip_train_quick(skills: Path, out: Path) -> dict:
    """`svip train --quick` of the switching-condition parts (q, tau) into `out`; its
    manifest."""
    command = [
        sys.executable, "-m", "svip.cli", "train", "--quick", "--parts", "q,tau",
        "--max-steps", "20", "--skills", str(skills), "--demos", str(skills), "--out", str(out),
    ]  # fmt: skip
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"svip train failed:\n{done.stdout}\n{done.stderr}"
    return json.loads((out / "manifest.json").read_text())


def synthetic_validator_data(rng: np.random.Generator, n: int) -> ValidatorDataset:
    q = np.tile([*START, 1.0, *START, 1.0], (n, 1)) + rng.normal(0, 0.1, (n, 14))
    positions = rng.uniform([-0.25, 0.3, 0.0], [0.25, 0.75, 0.1], (n, 3))
    features = np.column_stack([np.ones(n), np.zeros(n), rng.uniform(0.01, 0.05, (n, 3))])  # boxes
    delta = np.clip(np.linalg.norm(positions[:, :2] - [0.0, 0.5], axis=1) - 0.05, 0, None)
    return ValidatorDataset(q, positions, features, delta, np.arange(n) // 10)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """q and tau checkpoints from `svip train --quick` on a synthetic skill dataset, and a
    tiny validator fitted on synthetic data, in one folder."""
    folder = tmp_path_factory.mktemp("models")
    cfg = learning_config()
    rng = np.random.default_rng(0)
    skills = synthetic_skill_dataset(rng, 12).write(tmp_path_factory.mktemp("skills")).parent
    manifest = svip_train_quick(skills, folder)
    assert manifest["quick"] and manifest["command"].startswith("svip train --quick")
    assert {"q_generator", "tau_peg", "tau_socket"} <= set(manifest["parts"])
    manifest = make_manifest("test_graph_policy", 0, "synthetic")
    val_cfg = tiny(cfg["validator"], 50)
    val_cfg["model"] = {**val_cfg["model"], "q_dim": 12}  # the srv's 12 arm joints
    fitted_v = fit_validator(
        synthetic_validator_data(rng, 400), val_cfg, quick=True, progress=False
    )
    save_checkpoint(folder / "validator.pt", fitted_v.model, manifest)
    return folder


@pytest.fixture(scope="module")
def services(models, tmp_path_factory):
    graph = f"""
    graph: {{name: policy-test}}
    nodes:
      - name: switching_conditions
        module: svip_policy.switching_condition_service
        params: nodes/switching_conditions.yaml
        parameters: {{models_dir: "{models}", max_samples: 32, threads: 1}}
      - name: feasibility
        module: svip_policy.feasibility_service
        params: nodes/feasibility.yaml
        parameters: {{models_dir: "{models}", threads: 1}}
    """
    with launched(graph, tmp_path_factory.mktemp("graph")) as handle:
        yield handle


def box_cloud(centre, n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.asarray(centre) + rng.uniform(-1, 1, (n, 3)) * [0.06, 0.01, 0.01]


def switching_request(clouds: dict, n: int, seed: int, skill: str = "insert"):
    hdr = conv.header(0.0, "world")
    return GetSwitchingCondition.Request(
        skill=skill,
        object_names=list(clouds),
        object_clouds=[conv.cloud(c, None, hdr) for c in clouds.values()],
        num_samples=n,
        seed=seed,
    )


def sample(ros_node, request):
    reply = call_service(ros_node, GetSwitchingCondition, "get_switching_condition", request, 60)
    assert reply.success, reply.message
    return [conv.from_switching_condition(s) for s in reply.samples]


SCENE = {"peg": box_cloud([0.15, 0.5, 0.05]), "socket": box_cloud([-0.15, 0.5, 0.05], seed=1)}


def test_samples_have_the_shapes_and_are_reproducible(ros_node, services) -> None:
    first = sample(ros_node, switching_request(SCENE, 8, seed=7))
    assert len(first) == 8
    for q_pre, q_eff, trajectories in first:
        assert q_pre.shape == (12,) and q_eff.shape == (12,)
        assert [(o, g) for o, g, _, _ in trajectories] == [("peg", "right"), ("socket", "left")]
        for _, _, positions, rotations in trajectories:
            assert positions.shape == (HORIZON, 3) and rotations.shape == (HORIZON, 3, 3)
    again = sample(ros_node, switching_request(SCENE, 8, seed=7))
    other = sample(ros_node, switching_request(SCENE, 8, seed=8))
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[2][0][2], b[2][0][2])
    assert not np.allclose(first[0][0], other[0][0])
    assert not np.allclose(first[0][2][1][2], other[0][2][1][2])


def test_the_node_serves_the_checkpoints_svip_train_wrote(ros_node, services, models) -> None:
    """The reply is the joint sampling (Eq. 2) of the trained checkpoints, for the same seed."""
    from svip_policy.switching_condition_service import ObjectModel, sample_switching_conditions

    q_model, _ = load_model(models / "q_generator.pt", "q_generator")
    objects = {
        name: ObjectModel(gripper, load_model(models / f"tau_{name}.pt", "tau_generator")[0])
        for name, gripper in (("peg", "right"), ("socket", "left"))
    }
    assert all(o.model.uses_up for o in objects.values())  # conditioned on world up
    clouds = {name: c.astype(np.float32) for name, c in SCENE.items()}
    q, trajectories = sample_switching_conditions(q_model, objects, clouds, 5, seed=21)
    reply = sample(ros_node, switching_request(SCENE, 5, seed=21))
    for i, (q_pre, q_eff, served) in enumerate(reply):
        np.testing.assert_allclose(np.concatenate([q_pre, q_eff]), q[i], atol=1e-5)
        for (name, _, positions, rotations), (o, _, pos, rot) in zip(
            trajectories, served, strict=True
        ):
            assert name == o
            np.testing.assert_allclose(pos, positions[i], atol=1e-5)
            np.testing.assert_allclose(rot, rotations[i], atol=1e-5)


def test_trajectories_follow_the_clouds_in_the_world_frame(ros_node, services) -> None:
    shift = np.array([0.05, -0.04, 0.02])
    moved = {name: c + shift for name, c in SCENE.items()}
    here = sample(ros_node, switching_request(SCENE, 4, seed=3))
    there = sample(ros_node, switching_request(moved, 4, seed=3))
    for a, b in zip(here, there, strict=True):
        np.testing.assert_allclose(a[0], b[0], atol=1e-9)  # q does not depend on the clouds
        for (_, _, pa, ra), (_, _, pb, rb) in zip(a[2], b[2], strict=True):
            np.testing.assert_allclose(pb, pa + shift, atol=2e-4)
            np.testing.assert_allclose(rb, ra, atol=2e-4)


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"skill": "juggling"}, "unknown skill"),
        ({"num_samples": 0}, "num_samples"),
        ({"num_samples": 33}, "num_samples"),
        ({"clouds": {"peg": np.zeros((0, 3))}}, "points"),
        ({"clouds": {"peg": np.full((50, 3), np.nan)}}, "NaN"),
        ({"clouds": {"pole": SCENE["peg"]}}, "unknown objects"),
        ({"drop_cloud": True}, "object names but"),
        ({"variables": 3}, "variables must be one of"),
        ({"variables": GetSwitchingCondition.Request.SAMPLE_Q}, "SAMPLE_Q draws q alone"),
    ],
)
def test_bad_switching_requests_get_errors(ros_node, services, change, expected) -> None:
    request = switching_request(
        change.get("clouds", SCENE), 2, seed=0, skill=change.get("skill", "insert")
    )
    if "num_samples" in change:
        request.num_samples = change["num_samples"]
    request.variables = change.get("variables", request.variables)
    if change.get("drop_cloud"):
        request.object_clouds = request.object_clouds[:1]
    reply = call_service(ros_node, GetSwitchingCondition, "get_switching_condition", request, 60)
    assert not reply.success and expected in reply.message, reply.message
    assert len(reply.samples) == 0
    good = sample(ros_node, switching_request(SCENE, 1, seed=0))  # still serving
    assert len(good) == 1


def configurations(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.tile(START + START, (n, 1)) + rng.normal(0, 0.1, (n, 12))


def feasibility_request(q: np.ndarray, obstacles: np.ndarray, margin: float):
    states = []
    for row in q:
        full = np.concatenate([row[:6], [1.0], row[6:], [1.0]])  # the 14 joints, by name
        states.append(conv.cell_joint_state(0.0, full))
    msgs = [conv.obstacle(f"o{i}", o[:3], o[3:]) for i, o in enumerate(obstacles)]
    return CheckFeasibility.Request(
        skill="insert", start_configurations=states, obstacles=msgs, margin=margin
    )


def test_feasibility_matches_the_validator(ros_node, services, models) -> None:
    rng = np.random.default_rng(5)
    q = configurations(rng, 6)
    obstacles = np.array(
        [[0.0, 0.5, 0.05, 1, 0, 0.02, 0.02, 0.1], [0.2, 0.7, 0.05, 1, 0, 0.03, 0.03, 0.05]]
    )
    model, _ = load_model(models / "validator.pt", "validator")
    pairs = [(qi, o) for qi in q for o in obstacles]
    expected = model.predict(
        np.stack([p[0] for p in pairs]),
        np.stack([p[1][:3] for p in pairs]),
        np.stack([p[1][3:] for p in pairs]),
    ).reshape(6, 2)
    margin = float(np.median(expected.min(axis=1)))
    reply = call_service(
        ros_node, CheckFeasibility, "check_feasibility", feasibility_request(q, obstacles, margin)
    )
    assert reply.success, reply.message
    distances = np.asarray(reply.predicted_distance).reshape(6, 2)
    np.testing.assert_allclose(distances, expected, atol=1e-5)
    assert list(reply.safe) == list(np.all(expected > margin, axis=1))
    assert 0 < sum(reply.safe) < 6  # the median margin splits the batch


def test_bad_feasibility_requests_get_errors(ros_node, services) -> None:
    rng = np.random.default_rng(1)
    obstacle = np.array([[0.0, 0.5, 0.05, 1, 0, 0.02, 0.02, 0.1]])
    bad = {
        "unknown skill": feasibility_request(configurations(rng, 1), obstacle, 0.02),
        "no start configurations": feasibility_request(np.zeros((0, 12)), obstacle, 0.02),
        "margin": feasibility_request(configurations(rng, 1), obstacle, -1.0),
        "shape_feature": feasibility_request(configurations(rng, 1), obstacle, 0.02),
        "missing joints": feasibility_request(configurations(rng, 1), obstacle, 0.02),
        "NaN": feasibility_request(configurations(rng, 1), obstacle, 0.02),
    }
    bad["unknown skill"].skill = "juggling"
    bad["shape_feature"].obstacles[0].shape_feature = [1.0, 0.0, 0.02]
    bad["missing joints"].start_configurations[0] = conv.joint_state(0.0, ["left_waist"], [0.0])
    bad["NaN"].start_configurations[0].position[3] = float("nan")
    for expected, request in bad.items():
        reply = call_service(ros_node, CheckFeasibility, "check_feasibility", request)
        assert not reply.success and expected in reply.message, (expected, reply.message)
    good = feasibility_request(configurations(rng, 2), obstacle, 0.0)  # 0: the node's margin
    reply = call_service(ros_node, CheckFeasibility, "check_feasibility", good)
    assert reply.success and len(reply.safe) == 2 and len(reply.predicted_distance) == 2
    assert "margin 0.03" in reply.message  # planner.yaml safety_margin_m


@pytest.mark.parametrize(
    ("module", "missing"),
    [
        ("svip_policy.feasibility_service", "validator.pt"),
        ("svip_policy.switching_condition_service", "q_generator.pt"),
    ],
)
def test_a_missing_checkpoint_stops_the_node_with_a_clear_error(tmp_path, module, missing):
    env = {**os.environ, "ROS_LOG_DIR": str(tmp_path / "ros")}
    cmd = [sys.executable, "-m", module, "--ros-args", "-p", f"models_dir:={tmp_path}"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=ROOT, env=env)
    assert done.returncode != 0
    assert "checkpoint not found" in done.stderr and str(tmp_path / missing) in done.stderr


def test_a_14_number_validator_gets_the_training_mean_grippers() -> None:
    from svip_policy.feasibility_service import validator_configurations

    from svip.learning.validator import FeasibilityValidator, ValidatorConfig

    model = FeasibilityValidator(ValidatorConfig(q_dim=14))
    inputs = np.zeros((3, model.input_dim))
    inputs[:, 6], inputs[:, 13] = [0.1, 0.2, 0.3], [0.7, 0.8, 0.9]
    model.fit_normalization(torch.as_tensor(inputs, dtype=torch.float32))
    q12 = np.arange(24.0).reshape(2, 12)
    q = validator_configurations(model, q12)
    assert q.shape == (2, 14)
    np.testing.assert_allclose(q[:, [6, 13]], [[0.2, 0.8]] * 2, atol=1e-6)
    np.testing.assert_array_equal(np.delete(q, [6, 13], axis=1), q12)
    with pytest.raises(ValueError, match="12"):
        validator_configurations(model, np.zeros((2, 14)))
