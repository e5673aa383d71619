"""The feasibility service (node `feasibility`): the validator xi, paper Section III-C.

Service check_feasibility (svip_msgs/srv/CheckFeasibility): a batch of start configurations
(JointState, the 12 arm joints found by name, svip_ros.conversions.arm_joint_names; a
validator trained on the 14-number layout gets each gripper's training mean, as the planner's
svip.learning.skill_models does) and obstacles (position
and the 5-number shape feature nu) -> the predicted closest robot-obstacle distance over the
skill, row-major [configuration][obstacle], and per configuration the verdict SafeBiOp: every
predicted distance exceeds the margin. A request margin of 0 means the node's `margin`.

A bad request (unknown skill, no configurations, missing joints, NaN, a feature of the wrong
length, a negative margin, too large a batch) is answered with success=false and a message; the
node keeps serving. A missing checkpoint stops the node at start-up with an error naming it.
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node

from svip.action_layout import ARM_JOINT_COUNT, GRIPPERS, with_grippers
from svip.learning.validator import FeasibilityValidator, Obstacle, check_feasibility
from svip.skills.node_parameters import skill_node_parameters
from svip.skills.registry import find_skills
from svip_msgs.srv import CheckFeasibility
from svip_policy.models import load_checkpoint, set_threads
from svip_ros import conversions as conv
from svip_ros.node import declare, guarded_service, run


def validator_configurations(model: FeasibilityValidator, q12: np.ndarray) -> np.ndarray:
    """Start configurations (B, 12) (left 6, right 6) as the validator's q: a 14-number validator
    gets each gripper's mean value over its training starts (as svip.learning.skill_models)."""
    q12 = np.atleast_2d(np.asarray(q12, dtype=np.float64))
    if q12.shape[1] != ARM_JOINT_COUNT:
        raise ValueError(f"start configurations must be (B, {ARM_JOINT_COUNT}), got {q12.shape}")
    if model.config.q_dim == ARM_JOINT_COUNT:
        return q12
    return with_grippers(q12, model.input_mean.double().numpy()[GRIPPERS])


def request_margin(value: float, default: float) -> float:
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"margin must be a finite number >= 0, got {value}")
    return default if value == 0 else float(value)


class FeasibilityNode(Node):
    def __init__(self) -> None:
        super().__init__("feasibility")
        # an empty models_dir is the skill folder's models/ (svip.skills.node_parameters)
        self.skill = declare(self, "skill", "insert", "the skill whose validator is served")
        params = skill_node_parameters(
            find_skills().get(self.skill),
            models_dir=declare(self, "models_dir", "", "checkpoint folder"),
        )
        file = declare(self, "validator", "validator.pt", "validator checkpoint")
        self.margin = float(declare(self, "margin", 0.02, "default margin (m)"))
        self.max_queries = int(declare(self, "max_queries", 100000, "most configs x obstacles"))
        set_threads(int(declare(self, "threads", 1, "torch threads")))
        if not self.margin > 0:
            raise ValueError(f"margin must be positive, got {self.margin}")
        self.model, path = load_checkpoint(str(params.models_dir), file, FeasibilityValidator.kind)
        self.create_service(
            CheckFeasibility,
            "check_feasibility",
            guarded_service(self, "check_feasibility")(self.on_request),
        )
        self.get_logger().info(
            f"serving feasibility of '{self.skill}' ({path.name}, q_dim {self.model.config.q_dim}"
            f", margin {self.margin} m)"
        )

    def on_request(self, request, response):
        if request.skill != self.skill:
            raise ValueError(f"unknown skill '{request.skill}'; served: '{self.skill}'")
        margin = request_margin(request.margin, self.margin)
        q12 = conv.start_configurations(request.start_configurations, with_grippers=False)
        q = validator_configurations(self.model, q12)
        obstacles = []
        for msg in request.obstacles:
            _name, position, feature = conv.from_obstacle(msg)
            obstacles.append(Obstacle(position, feature))
        if len(q) * max(1, len(obstacles)) > self.max_queries:
            raise ValueError(
                f"{len(q)} configurations x {len(obstacles)} obstacles exceed max_queries "
                f"{self.max_queries}"
            )
        deltas, safe = check_feasibility(self.model, q, obstacles, margin)
        response.predicted_distance = np.asarray(deltas, dtype=np.float64).reshape(-1).tolist()
        response.safe = [bool(s) for s in safe]
        response.success = True
        response.message = f"{int(np.sum(safe))}/{len(safe)} safe at margin {margin} m"
        return response


def main() -> int:
    return run(FeasibilityNode, threads=1)


if __name__ == "__main__":
    raise SystemExit(main())
