"""The switching-condition service (node `switching_conditions`), paper Section III-B.

Service get_switching_condition (svip_msgs/srv/GetSwitchingCondition): for a skill and the
current object clouds (one PointCloud2 per object name, world frame), N samples of
q = <q_pre, q_eff> (12 + 12 joints: left 6, right 6) and of tau_o for every object of the
request, from the learned generators. Trajectory poses come out in the clouds' frame (the
world): the trajectory generator is SE(3)-equivariant. With joint_sampling, all variables are
drawn in one DDPM chain by the combined score of Eq. 2 (svip.learning.joint_sampler).

The request's `variables` says what is drawn: SAMPLE_ALL (0, the default) as above; SAMPLE_Q,
q alone; SAMPLE_TAU, each object's tau_o alone. The last two are the planner's own draws
(svip.learning.skill_models q_samples and tau_samples, the same code the planner runs in
process), so that a planner whose streams call this node (svip_planner.service_models) plans
exactly what it would plan with the models in its own process.

The request's seed seeds the torch.Generator of the call (SAMPLE_TAU: of each object's draw):
the same request gives the same samples. Clouds may be in `world` or in the camera's optical
frame (parameter `camera_frame`), brought into the world by the latest /top/camera_pose
(svip_ros.frames). A bad request (unknown skill or object, empty or NaN cloud, a cloud in
another frame, or in the camera's before its pose has come, names/clouds mismatch,
num_samples 0 or above max_samples, an unknown `variables`, clouds with SAMPLE_Q, clouds so far
away that the generators' samples are not finite) is answered with success=false and a
message; the node keeps serving. Checkpoints: see config/nodes/switching_conditions.yaml; a
missing one stops the node at start-up with an error naming the file (exit code 2).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from rclpy.node import Node

from svip.learning.generators import QGenerator, TauGenerator
from svip.learning.joint_sampler import JointSampler
from svip.learning.skill_models import q_samples, tau_samples
from svip.skills.node_parameters import skill_node_parameters
from svip.skills.registry import find_skills
from svip_msgs.srv import GetSwitchingCondition
from svip_policy.models import load_checkpoint, set_threads
from svip_ros import conversions as conv
from svip_ros.frames import CAMERA_FRAME, KnownFrames
from svip_ros.node import declare, guarded_service, run
from svip_ros.on_demand import OnDemand

Request = GetSwitchingCondition.Request
VARIABLES = {
    Request.SAMPLE_ALL: "SAMPLE_ALL",
    Request.SAMPLE_Q: "SAMPLE_Q",
    Request.SAMPLE_TAU: "SAMPLE_TAU",
}


@dataclass(frozen=True)
class ObjectModel:
    gripper: str
    model: TauGenerator


def sample_switching_conditions(
    q_model: QGenerator,
    objects: dict[str, ObjectModel],
    clouds: dict[str, np.ndarray],
    n: int,
    seed: int,
    joint: bool = True,
) -> tuple[np.ndarray, list[tuple[str, str, np.ndarray, np.ndarray]]]:
    """q (n, 24) and, per object of `clouds` (in their order), (object, gripper, positions
    (n, H, 3), rotations (n, H, 3, 3)) in the clouds' frame. Reproducible from `seed`."""
    unknown = [name for name in clouds if name not in objects]
    if unknown:
        raise ValueError(f"unknown objects {unknown}; this skill knows {sorted(objects)}")
    generator = torch.Generator().manual_seed(int(seed))
    names = list(clouds)
    tensors = [torch.as_tensor(clouds[name], dtype=torch.float32) for name in names]
    models = [objects[name].model for name in names]
    if joint:
        sample = JointSampler(q_model, models).sample(tensors, n, generator)
        q, taus = sample.q, sample.taus
    else:
        q = q_model.sample(n, generator)
        taus = [m.sample(c, n, generator) for m, c in zip(models, tensors, strict=True)]
    trajectories = [
        (
            name,
            objects[name].gripper,
            tau.positions.double().numpy(),
            tau.rotations.double().numpy(),
        )
        for name, tau in zip(names, taus, strict=True)
    ]
    return q.double().numpy(), trajectories


class SwitchingConditionNode(Node):
    def __init__(self) -> None:
        super().__init__("switching_conditions")
        # empty parameters ("", [""]) are the skill folder's (svip.skills.node_parameters)
        self.skill = declare(self, "skill", "insert", "the skill whose generators are served")
        params = skill_node_parameters(
            find_skills().get(self.skill),
            models_dir=declare(self, "models_dir", "", "checkpoint folder"),
            tau_objects=declare(self, "objects", [""], "objects with a tau generator"),
            grippers=declare(self, "grippers", [""], "gripper of each object"),
            tau_generators=declare(self, "tau_generators", [""], "tau checkpoint of each object"),
        )
        q_file = declare(self, "q_generator", "q_generator.pt", "q generator checkpoint")
        self.max_samples = int(declare(self, "max_samples", 64, "most samples per request"))
        self.joint = bool(declare(self, "joint_sampling", True, "one chain by Eq. 2"))
        set_threads(int(declare(self, "threads", 1, "torch threads")))
        models_dir = str(params.models_dir)
        self.q_model, q_path = load_checkpoint(models_dir, q_file, QGenerator.kind)
        if self.q_model.dim != 24:
            raise ValueError(f"{q_path}: q generator of dimension {self.q_model.dim}, need 24")
        self.objects: dict[str, ObjectModel] = {}
        for name, gripper, file in zip(
            params.tau_objects, params.grippers, params.tau_generators, strict=True
        ):
            model, _ = load_checkpoint(models_dir, file, TauGenerator.kind)
            self.objects[name] = ObjectModel(gripper, model)
        self.min_points = min(m.model.config.model.encoder.knn + 1 for m in self.objects.values())
        # clouds in the camera's optical frame are brought into the world by its pose, read
        # when a request needs it (svip_ros.on_demand: the 10 Hz poses wake nothing idle)
        camera_frame = declare(self, "camera_frame", CAMERA_FRAME, "the camera's optical frame")
        self.on_demand = OnDemand(self)
        self.frames = KnownFrames(self.on_demand, camera_frame)
        self.create_service(
            GetSwitchingCondition,
            "get_switching_condition",
            guarded_service(self, "get_switching_condition")(self.on_request),
        )
        self.get_logger().info(
            f"serving switching conditions of '{self.skill}' (q from {q_path.name}, tau for "
            f"{sorted(self.objects)}), at most {self.max_samples} samples"
        )

    def check(self, request: GetSwitchingCondition.Request) -> dict[str, np.ndarray]:
        if request.skill != self.skill:
            raise ValueError(f"unknown skill '{request.skill}'; served: '{self.skill}'")
        if not 1 <= request.num_samples <= self.max_samples:
            raise ValueError(
                f"num_samples must be in 1..{self.max_samples}, got {request.num_samples}"
            )
        if request.variables not in VARIABLES:
            raise ValueError(
                f"variables must be one of {', '.join(f'{v} ({n})' for v, n in VARIABLES.items())}"
                f", got {request.variables}"
            )
        if request.variables == Request.SAMPLE_Q:
            if request.object_names or request.object_clouds:
                raise ValueError("variables SAMPLE_Q draws q alone: give no objects nor clouds")
            return {}
        clouds = conv.object_clouds(
            request.object_names,
            request.object_clouds,
            self.min_points,
            to_world=self.frames.to_world,
        )
        unknown = [name for name in clouds if name not in self.objects]
        if unknown:
            raise ValueError(
                f"unknown objects {unknown}; '{self.skill}' has {sorted(self.objects)}"
            )
        return clouds

    def draw(self, request, clouds: dict[str, np.ndarray]):
        """q (n, 24) or None and the trajectories per object, as the request's variables say."""
        n, seed = int(request.num_samples), int(request.seed)
        if request.variables == Request.SAMPLE_Q:
            return q_samples(self.q_model, n, seed), []
        if request.variables == Request.SAMPLE_TAU:
            trajectories = []
            for name, cloud in clouds.items():
                tau = tau_samples(self.objects[name].model, name, cloud, n, seed)
                trajectories.append(
                    (name, self.objects[name].gripper, tau[..., :3, 3], tau[..., :3, :3])
                )
            return None, trajectories
        return sample_switching_conditions(self.q_model, self.objects, clouds, n, seed, self.joint)

    def on_request(self, request, response):
        clouds = self.check(request)
        start = time.perf_counter()
        q, trajectories = self.draw(request, clouds)
        finite = (q is None or np.all(np.isfinite(q))) and all(
            np.all(np.isfinite(p)) and np.all(np.isfinite(r)) for _, _, p, r in trajectories
        )
        if not finite:  # clouds far outside the cell (km away) overflow the generators
            reach = max(float(np.abs(c).max()) for c in clouds.values())
            raise ValueError(
                f"the generators gave non-finite samples for these clouds (their points reach "
                f"{reach:.3g} m from the world origin; the cell's lie within about 1 m)"
            )
        for i in range(int(request.num_samples)):
            per_object = [(o, g, p[i], r[i]) for o, g, p, r in trajectories]
            q_pre, q_eff = (None, None) if q is None else (q[i, :12], q[i, 12:])
            response.samples.append(conv.switching_condition(q_pre, q_eff, per_object))
        response.success = True
        response.message = f"{len(response.samples)} samples in {time.perf_counter() - start:.3f} s"
        return response


def main() -> int:
    return run(SwitchingConditionNode, threads=1)


if __name__ == "__main__":
    raise SystemExit(main())
