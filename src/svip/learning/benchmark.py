"""CPU timings of the learned models: generator latency for N samples (q, tau, joint),
validator throughput, policy inference per action chunk. Works on trained or freshly built
models (the cost does not depend on the weights)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from svip.learning.checkpoint import parameter_count
from svip.learning.generators import QGenerator, TauGenerator
from svip.learning.joint_sampler import JointSampler
from svip.learning.policy import BimanualPolicy, PolicyRunner
from svip.learning.validator import FeasibilityValidator, Obstacle, check_feasibility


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


def benchmark(
    q_model: QGenerator,
    tau_model: TauGenerator,
    validator: FeasibilityValidator,
    policy: BimanualPolicy,
    samples: int = 16,
    cloud_points: int = 64,
    validator_batch: int = 4096,
    repeats: int = 5,
) -> dict[str, Any]:
    """All timings, with parameter counts, as a dictionary (printable as JSON)."""
    cloud = demo_cloud(cloud_points)
    g = torch.Generator()
    joint = JointSampler(q_model, [tau_model, tau_model])
    rng = np.random.default_rng(0)
    q = rng.normal(size=(validator_batch, validator.config.q_dim))
    obstacle = [Obstacle(np.array([0.0, 0.5, 0.15]), np.array([0, 1, 0.02, 0.15, 0]))]
    val = time_call(lambda: check_feasibility(validator, q, obstacle, 0.02), repeats)
    runner = PolicyRunner(policy, seed=0)
    c = policy.config
    proprio = np.zeros(c.proprio_dim)
    clouds = [demo_cloud(200, i).numpy() for i in range(c.n_objects)]

    def chunk() -> None:
        runner.queue.clear()
        runner.step(proprio, clouds)

    return {
        "threads": torch.get_num_threads(),
        "samples": samples,
        "q_generator": {
            **time_call(lambda: q_model.sample(samples, g.manual_seed(0)), repeats),
            "parameters": parameter_count(q_model),
            "sampling": q_model.config.sampling.to_dict(),
        },
        "tau_generator": {
            **time_call(lambda: tau_model.sample(cloud, samples, g.manual_seed(0)), repeats),
            "parameters": parameter_count(tau_model),
            "cloud_points": cloud_points,
            "sampling": tau_model.config.sampling.to_dict(),
        },
        "joint_q_and_two_taus": time_call(
            lambda: joint.sample([cloud, cloud], samples, g.manual_seed(0)), repeats
        ),
        "validator": {
            "queries_per_s": validator_batch / val["median_s"],
            "batch": validator_batch,
            "parameters": parameter_count(validator),
        },
        "policy": {
            **time_call(chunk, repeats * 2),
            "per": "action chunk",
            "head": c.head,
            "horizon": c.horizon,
            "parameters": parameter_count(policy),
        },
    }
