"""CPU timings of the learned models (`svip bench learning`): generator latency for N samples
(q, tau, and the joint chain of Eq. 2), validator throughput, policy inference per action
chunk; each against a baseline timed in the same run:

- generators: the configured sampler (DDIM, few steps) against ancestral DDPM over every
  diffusion step; the joint chain against sampling q and each tau on its own;
- validator: the MLP's predicted delta against what it replaces, FCL's closest robot-obstacle
  distance swept over a skill trajectory (forward kinematics of its kept steps included);
- policy: the loaded head against the other head (fresh weights, same config).

Works on the shipped models (the models/ of train.yaml's skill folder) or on freshly built ones
(the cost does not depend on the weights)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from svip.action_layout import with_grippers
from svip.learning.checkpoint import CheckpointError, parameter_count
from svip.learning.generators import (
    QGenerator,
    QGeneratorConfig,
    SamplingConfig,
    TauGenerator,
    TauGeneratorConfig,
)
from svip.learning.joint_sampler import JointSampler
from svip.learning.policy import BimanualPolicy, PolicyConfig, PolicyRunner
from svip.learning.validator import (
    FeasibilityValidator,
    Obstacle,
    ValidatorConfig,
    check_feasibility,
)

ANCESTRAL = SamplingConfig("ddpm", None, 1.0)


def time_call(fn: Callable[[], Any], repeats: int = 5, warmup: int = 1) -> dict[str, float]:
    """Median and minimum wall time (s) of fn() over `repeats` calls after `warmup` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"median_s": statistics.median(times), "min_s": min(times)}


def demo_cloud(n: int, seed: int = 0) -> torch.Tensor:
    """A peg-sized box cloud (n, 3) for timing."""
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, 3, generator=g) * 2 - 1) * torch.tensor([0.06, 0.01, 0.01]) + 0.2


@dataclass
class Models:
    q: QGenerator
    tau: TauGenerator
    validator: FeasibilityValidator
    policy: BimanualPolicy
    source: str  # where they come from


def fresh_models(learning: dict[str, Any]) -> Models:
    torch.manual_seed(0)
    return Models(
        QGenerator(QGeneratorConfig.from_dict(learning["q_generator"])).eval(),
        TauGenerator(TauGeneratorConfig.from_dict(learning["tau_generator"])).eval(),
        FeasibilityValidator(ValidatorConfig.from_dict(learning["validator"]["model"])).eval(),
        BimanualPolicy(PolicyConfig.from_dict(learning["policy"]["model"])).eval(),
        "fresh weights (learning.yaml)",
    )


def load_models(folder: str, learning: dict[str, Any]) -> Models:
    """The shipped models of `folder` (the peg's tau generator), or fresh ones if absent."""
    from svip.learning.skill_models import LearnedSkillModels

    try:
        m = LearnedSkillModels.load(folder)
    except (CheckpointError, FileNotFoundError):
        return fresh_models(learning)
    fresh = fresh_models(learning)
    tau = m.tau_models.get("peg") or next(iter(m.tau_models.values()), fresh.tau)
    return Models(m.q_model, tau, m.validator, m.policy_model or fresh.policy, folder)


def generator_timings(models: Models, samples: int, repeats: int) -> dict[str, Any]:
    cloud = demo_cloud(512)
    g = torch.Generator()
    q, tau = models.q, models.tau
    joint = JointSampler(q, [tau, tau])

    def separate() -> None:
        q.sample(samples, g.manual_seed(0))
        tau.sample(cloud, samples, g)
        tau.sample(cloud, samples, g)

    return {
        "q": time_call(lambda: q.sample(samples, g.manual_seed(0)), repeats),
        "q_ancestral": time_call(lambda: q.sample(samples, g.manual_seed(0), ANCESTRAL), repeats),
        "tau": time_call(lambda: tau.sample(cloud, samples, g.manual_seed(0)), repeats),
        "tau_ancestral": time_call(
            lambda: tau.sample(cloud, samples, g.manual_seed(0), ANCESTRAL), repeats
        ),
        "joint": time_call(
            lambda: joint.sample([cloud, cloud], samples, g.manual_seed(0)), repeats
        ),
        "separate": time_call(separate, repeats),
    }


def skill_trajectory(q_model: QGenerator, grip: float, steps: int) -> np.ndarray:
    """(steps, 14): a straight joint-space path from a sampled q_pre to its q_eff."""
    q = q_model.sample(1, torch.Generator().manual_seed(0)).double().numpy()[0]
    ends = [with_grippers(half, grip) for half in (q[:12], q[12:])]  # q_pre, q_eff
    u = np.linspace(0.0, 1.0, steps)[:, None]
    return (1 - u) * ends[0] + u * ends[1]


def fcl_queries_per_s(
    learning: dict[str, Any], q_model: QGenerator, obstacles: int, steps: int
) -> dict[str, float]:
    """FCL's swept distance as the validator's data set computes it: one skill trajectory
    (forward kinematics of every stride-th step), then one query per sampled obstacle."""
    from svip.cell.scene import build_model
    from svip.collision import CollisionWorld
    from svip.learning.validator_dataset import (
        ObstacleSampler,
        ObstacleSamplerConfig,
        SweptDistance,
    )

    section = learning["validator"]
    sampler = ObstacleSampler(ObstacleSamplerConfig.from_dict(section["obstacles"]))
    rng = np.random.default_rng(0)
    shapes = [sampler(rng) for _ in range(obstacles)]
    swept = SweptDistance(CollisionWorld(build_model()))
    traj = skill_trajectory(q_model, 0.5, steps)
    start = time.perf_counter()
    movers = swept.prepare(traj, int(section["dataset"]["stride"]))
    for shape in shapes:
        swept.distance(movers, shape)
    seconds = time.perf_counter() - start
    return {"queries_per_s": obstacles / seconds, "seconds": seconds, "steps": steps}


def validator_queries_per_s(models: Models, batch: int, repeats: int) -> dict[str, float]:
    v = models.validator
    q = np.random.default_rng(0).normal(size=(batch, v.config.q_dim))
    obstacle = [Obstacle(np.array([0.0, 0.5, 0.15]), np.array([0, 1, 0.02, 0.15, 0]))]
    t = time_call(lambda: check_feasibility(v, q, obstacle, 0.02), repeats)
    return {"queries_per_s": batch / t["median_s"], "batch": batch}


def policy_chunk(policy: BimanualPolicy, repeats: int) -> dict[str, float]:
    runner = PolicyRunner(policy, seed=0)
    c = policy.config
    proprio = np.zeros(c.proprio_dim)
    clouds = [demo_cloud(200, i).numpy() for i in range(c.n_objects)]

    def chunk() -> None:
        runner.queue.clear()
        runner.step(proprio, clouds)

    return time_call(chunk, repeats)


def other_head(policy: BimanualPolicy) -> BimanualPolicy:
    head = "regression" if policy.config.head == "diffusion" else "diffusion"
    torch.manual_seed(0)
    return BimanualPolicy(replace(policy.config, head=head)).eval()


def benchmark(
    models: Models,
    learning: dict[str, Any],
    samples: int = 16,
    validator_batch: int = 4096,
    fcl_obstacles: int = 60,
    skill_steps: int = 250,
    repeats: int = 5,
) -> dict[str, Any]:
    """All timings, with parameter counts, as a dictionary (printable as JSON)."""
    other = other_head(models.policy)
    return {
        "models": models.source,
        "threads": torch.get_num_threads(),
        "samples": samples,
        "generators": generator_timings(models, samples, repeats),
        "sampling": {
            "q": models.q.config.sampling.to_dict(),
            "tau": models.tau.config.sampling.to_dict(),
        },
        "diffusion_steps": {"q": models.q.diffusion.steps, "tau": models.tau.diffusion.steps},
        "validator": validator_queries_per_s(models, validator_batch, repeats),
        "fcl": fcl_queries_per_s(learning, models.q, fcl_obstacles, skill_steps),
        "policy": {models.policy.config.head: policy_chunk(models.policy, repeats * 2)},
        "policy_baseline": {other.config.head: policy_chunk(other, repeats * 2)},
        "parameters": {
            "q": parameter_count(models.q),
            "tau": parameter_count(models.tau),
            "validator": parameter_count(models.validator),
            "policy": parameter_count(models.policy),
        },
    }


def report(r: dict[str, Any]) -> list[str]:
    """The printed lines of a benchmark result."""
    g, n = r["generators"], r["samples"]

    def ms(t: dict[str, float]) -> str:
        return f"{t['median_s'] * 1e3:.1f} ms"

    def vs(a: dict[str, float], b: dict[str, float]) -> str:
        return f"{b['median_s'] / a['median_s']:.1f}x"

    s, k = r["sampling"], r["diffusion_steps"]
    (head, pol), (base_head, base) = (
        next(iter(r["policy"].items())),
        next(iter(r["policy_baseline"].items())),
    )
    val, fcl = r["validator"]["queries_per_s"], r["fcl"]["queries_per_s"]
    return [
        f"models: {r['models']}; torch threads {r['threads']}; CPU; medians",
        f"q generator, {n} samples ({s['q']['method']} {s['q']['steps']} steps): {ms(g['q'])}"
        f" (ancestral DDPM, {k['q']} steps: {ms(g['q_ancestral'])}; {vs(g['q'], g['q_ancestral'])}"
        " faster)",
        f"tau generator, {n} samples ({s['tau']['method']} {s['tau']['steps']} steps): "
        f"{ms(g['tau'])} (ancestral DDPM, {k['tau']} steps: {ms(g['tau_ancestral'])}; "
        f"{vs(g['tau'], g['tau_ancestral'])} faster)",
        f"joint q + 2 tau (Eq. 2, one chain), {n} samples: {ms(g['joint'])} (separately: "
        f"{ms(g['separate'])}; ratio {g['joint']['median_s'] / g['separate']['median_s']:.2f})",
        f"validator: {val:,.0f} queries/s (batch {r['validator']['batch']}; FCL swept distance "
        f"over a {r['fcl']['steps']}-step skill: {fcl:,.1f} queries/s; {val / fcl:,.0f}x)",
        f"policy ({head} head): {ms(pol)} per action chunk ({base_head} head: {ms(base)}; "
        f"ratio {pol['median_s'] / base['median_s']:.2f})",
        "parameters: " + ", ".join(f"{k} {v:,}" for k, v in r["parameters"].items()),
    ]


def run() -> None:
    from svip.config import load_yaml
    from svip.learning.fitting import learning_config
    from svip.skills.registry import find_skills

    learning = learning_config()
    torch.set_num_threads(int(learning.get("threads", 1)))
    folder = find_skills().get(str(load_yaml("train.yaml")["skill"]))
    models = load_models(str(folder.trained_models_dir()), learning)
    for line in report(benchmark(models, learning)):
        print(line)
