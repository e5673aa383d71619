"""The streams of the SViP domain, bound to the robot: learned generators (grasps and
object-centric trajectories tau_o from the object's cloud; bimanual start/end configurations),
IK, placements, OMPL motions with FCL checks against the perceived objects, IsReachable and
SafeBiOp (the feasibility validator).

Values: conf = 6 joint positions of one arm; pose = (x, y, z, yaw) of an object's frame;
grasp = 4x4 gripper-centre pose in the object's frame; traj = an object-centric approach
(K, 4, 4) in the object's frame (for sample-grasp), or a dict (for ik and motions).
Motions are checked against the table and the other arm at its configuration in the scene
(where movable objects will be depends on the plan); approach configurations against every
object as perceived; the executive re-plans each motion from the measured scene before running
it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import fcl
import numpy as np

from svip.action_layout import ARM_JOINTS, GRIPPER
from svip.cell.cell_config import cell_config
from svip.cell.kinematics import Pose, arm_kinematics, can_grasp_from_above
from svip.cell.layout import arm_layout
from svip.cell.scene import build_model
from svip.collision import CollisionWorld, Shape
from svip.config import config_loader, load_yaml
from svip.planning.deadline import Deadline
from svip.planning.motion import MotionPlanner
from svip.planning.scene import TABLE_Z, PlanningScene, is_cylinder, pose_matrix, yaw_matrix

if TYPE_CHECKING:
    from svip.planning.model_set import SkillModelSet


class SkillModels(Protocol):
    """The learned parts of one skill the streams use (see svip.learning.skill_models); the
    streams ask a SkillModelSet (svip.planning.model_set) for the skill's."""

    def has_tau(self, obj: str) -> bool: ...

    def sample_tau(
        self, obj: str, cloud: np.ndarray, n: int, seed: int, frame: np.ndarray | None = None
    ) -> np.ndarray:
        """(n, K, 4, 4) gripper poses in the world approaching and grasping `obj`; `frame`:
        the object's perceived frame (4x4), for models that put a recorded approach on it."""
        ...

    def sample_q(self, skill: str, n: int, seed: int) -> np.ndarray:
        """(n, 24): q_pre (left 6, right 6) and q_eff (left 6, right 6) of the skill."""
        ...

    def biop_distance(
        self, skill: str, q_start: np.ndarray, position: np.ndarray, feature: np.ndarray
    ) -> np.ndarray:
        """Predicted closest robot-obstacle distance (N,) for start configurations (N, 12)."""
        ...


@dataclass(frozen=True)
class StreamSettings:
    tau_batch: int
    q_batch: int
    placement_boxes: tuple[dict[str, tuple[float, float]], ...]
    placement_attempts: int
    placement_clearance: float
    drop_height: float  # a container's drop: the object's floor this far above the container's
    reach_max_tilt: float
    safety_margin: float
    motion_checks: int  # a motion's search budget: configurations checked for collision
    carry_max_tilt: float
    collision_padding: float
    conf_clearance: float
    geometric_grasp: dict[str, Any]
    # place-level: a leaning object is set down level this far along its axis toward its low
    # end from where it leaned (clear of the support under its raised end)
    level_shift: float
    # a joined pair is carried down until its lowest part's floor is this far above the region
    # (both arms then let go: it drops this far)
    joined_release: float = 0.003

    @classmethod
    @config_loader
    def load(cls, name: str = "planner.yaml") -> StreamSettings:
        raw = load_yaml(name)["streams"]
        boxes = tuple(
            {k: (float(v[0]), float(v[1])) for k, v in box.items()}
            for box in raw["placement_boxes"]
        )
        return cls(
            tau_batch=int(raw["tau_batch"]),
            q_batch=int(raw["q_batch"]),
            placement_boxes=boxes,
            placement_attempts=int(raw["placement_attempts"]),
            placement_clearance=float(raw["placement_clearance_m"]),
            drop_height=float(raw["drop_height_m"]),
            reach_max_tilt=math.radians(float(raw["reach_max_tilt_deg"])),
            safety_margin=float(raw["safety_margin_m"]),
            motion_checks=int(raw["motion_checks"]),
            carry_max_tilt=math.radians(float(raw["carry_max_tilt_deg"])),
            collision_padding=float(raw["collision_padding_m"]),
            conf_clearance=float(raw["conf_clearance_m"]),
            geometric_grasp=dict(raw["geometric_grasp"]),
            level_shift=float(raw["leaning_set_down_shift_m"]),
            joined_release=float(raw["joined_release_m"]),
        )


def orthonormal(R: np.ndarray) -> np.ndarray:
    """The rotation nearest to R (a generator's output is orthonormal only approximately)."""
    u, _, vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def side_rotation(azimuth: float, pitch: float) -> np.ndarray:
    """Gripper x (the approach) pointing at `azimuth` in the table plane, tilted down by `pitch`
    (pi/2: straight down, as top_down_rotation(azimuth)); fingers closing along the horizontal
    axis across it."""
    x = np.array(
        [math.cos(pitch) * math.cos(azimuth), math.cos(pitch) * math.sin(azimuth), -math.sin(pitch)]
    )
    y = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])
    return np.column_stack([x, y, np.cross(x, y)])


def approach_in_object_frame(
    R: np.ndarray, points: list[np.ndarray], T_inv: np.ndarray
) -> np.ndarray:
    """Gripper poses (K, 4, 4) at world `points` with world rotation R, in the object's frame
    (T_inv: world -> object)."""
    poses = np.tile(np.eye(4), (len(points), 1, 1))
    poses[:, :3, :3], poses[:, :3, 3] = R, np.asarray(points)
    return T_inv @ poses


def symmetry_turns(obj: str) -> tuple[float, ...]:
    """The turns about an object's vertical axis (radians, 0 first) that leave it looking the
    same (config/objects.yaml yaw_symmetry n: k * 2 pi / n; a box (0, pi)); (0,) for one that
    looks the same at any turn (turning a grasp of it finds nothing new) or at none."""
    n = cell_config().objects[obj].yaw_symmetry
    return tuple(2.0 * math.pi * k / n for k in range(n)) if n > 1 else (0.0,)


def rotate_about_object_z(tau: np.ndarray, angle: float) -> np.ndarray:
    """Gripper poses (K, 4, 4) in an object's frame turned by `angle` about the object's z."""
    R = np.eye(4)
    R[:3, :3] = yaw_matrix(angle)
    return R @ tau


class SViPStreams:
    """Stream implementations over one planning scene (make a new one per planning call).
    `models`: each skill's learned models, by the skill's name. `deadline`: the planning
    call's; a motion may take what is left of it (its work is bounded by its own budget of
    collision checks, not by a time: MotionPlanner), and a sample loop ends once it has
    passed."""

    def __init__(
        self,
        scene: PlanningScene,
        models: SkillModelSet,
        settings: StreamSettings | None = None,
        seed: int = 0,
        regions: dict[str, Any] | None = None,
        deadline: Deadline | None = None,
    ) -> None:
        self.scene = scene
        self.deadline = deadline if deadline is not None else Deadline.never()
        self.regions = dict(regions or {})  # named regions (scene_graph Region) besides the table
        self.models = models
        self.settings = settings or StreamSettings.load()
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.world = CollisionWorld(build_model(), padding=self.settings.collision_padding)
        # Motion streams check the arms against the table and each other only: where movable
        # objects will be depends on the plan (SafeBiOp and the executive's re-planning from
        # the measured scene cover them).
        self.free_world = CollisionWorld(build_model(), padding=self.settings.collision_padding)
        self.motion = MotionPlanner(self.free_world, seed=seed)
        self.velocity = None
        for name, obj in scene.objects.items():
            self.world.set_obstacle(name, obj.shape())
        # an object in a gripper now (a replan mid-task) moves with it: it is no obstacle to
        # the arm holding it (IK of the other arm still keeps clear of it)
        for edge in scene.scene_graph().edges:
            if edge.predicate == "AtGrasp" and edge.child in self.world.obstacles:
                self.world.attach(edge.parent, edge.child, scene.q)
        self._reachable: dict[tuple, bool] = {}
        # (skill, arm) -> (object, grasp 4x4): what `arm` holds at a start configuration of
        # `skill` (the demonstrations' typical grasp, svip.planning.skill_grasps); set by the
        # planner. test-cfree-conf keeps it clear too at the starts sample-biop-conf gave.
        self.start_holds: dict[tuple[str, str], tuple[str, np.ndarray]] = {}
        self._starts: dict[tuple[str, bytes], str] = {}  # (arm, conf) -> the skill it starts

    def as_dict(self) -> dict[str, Any]:
        return {
            "sample-grasp": self.sample_grasp,
            "ik": self.ik,
            "sample-placement": self.sample_placement,
            "sample-level-placement": self.sample_level_placement,
            "sample-biop-conf": self.sample_biop_conf,
            "plan-free-motion": self.plan_free_motion,
            "plan-holding-motion": self.plan_holding_motion,
            "test-reachable": self.test_reachable,
            "test-safe-biop": self.test_safe_biop,
            "test-cfree-conf": self.test_cfree_conf,
            "plan-joined-placement": self.plan_joined_placement,
        }

    # -- grasps -----------------------------------------------------------------------------
    def sample_grasp(self, arm: str, obj: str) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(g, tau) in the object's frame: from the learned generator conditioned on the
        object's cloud, each sample also turned about the object's z by each turn that leaves
        it looking the same (objects.yaml yaw_symmetry: a box's half turn, a cube's quarter
        turns; its cloud cannot tell them apart), or geometric top-down grasps for objects no
        demonstration grasped. An object declared a copy of another (objects.yaml copy_of:
        Table-to-Bin's cubes of the handoff's) takes that one's generators, conditioned on its
        own cloud."""
        perceived = self.scene.objects.get(obj)
        if perceived is None:
            return
        T_inv = np.linalg.inv(pose_matrix(perceived.pose))
        learned_as = cell_config().objects[obj].learned_as
        skills = self.models.tau_skills(learned_as)
        if not skills:
            yield from self._geometric_grasps(arm, obj)
            return
        turns = symmetry_turns(obj)
        frame = pose_matrix(perceived.pose)
        # The generator is equivariant in cloud and up together: a leaning object's grasps
        # follow its lean given its own up (its perceived frame's z), and lie in its frame as
        # the demonstrated grasps lie in a flat one's; the world's up for one lying flat.
        # (Passed only then: the demonstrations' generator takes no up, it puts its recorded
        # approaches on `frame`, tilted with it.)
        lean = {"up": frame[:3, 2]} if perceived.pitch else {}
        for batch in range(1000):
            if self.deadline.passed():
                return
            # the skills with a generator for obj take turns (SkillModelSet.tau_skills)
            generator = self.models.of(skills[batch % len(skills)])
            taus = generator.sample_tau(
                learned_as,
                perceived.cloud,
                self.settings.tau_batch,
                self.seed * 1000 + batch,
                frame=frame,
                **lean,
            )
            for tau_world in taus:
                tau = T_inv @ tau_world
                for angle in turns:
                    turned = rotate_about_object_z(tau, angle)
                    yield turned[-1], turned

    def _geometric_grasps(self, arm: str, obj: str) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Grasps of an upright object that no demonstration grasped (the pole): the gripper
        comes from the arm's side, level or pitched down, fingers closing across the object's
        vertical axis at a height along it, and approaches along its own x axis."""
        perceived = self.scene.objects[obj]
        g = self.settings.geometric_grasp
        T_inv = np.linalg.inv(pose_matrix(perceived.pose))
        centre = perceived.centre
        base = self._arm_base(arm)
        facing = math.atan2(centre[1] - base[1], centre[0] - base[0])
        z_low, z_high = perceived.floor(), perceived.top  # a camera above sees its top only
        if z_high - z_low < 2.0 * float(np.max(perceived.half_extents[:2])):
            yield from self._lying_grasps(perceived, T_inv)  # it fell over: grasp from above
            return
        for height in g["heights"]:
            for pitch in g["pitches_deg"]:
                for turn in g["yaw_offsets_deg"]:
                    R = side_rotation(facing + math.radians(turn), math.radians(pitch))
                    grasp = np.array([centre[0], centre[1], z_low + height * (z_high - z_low)])
                    # level at `slide_m` above the grasp, then down onto it: a placed object
                    # is carried above its pose and lowered, never dragged over the table
                    above = grasp + np.array([0.0, 0.0, g["slide_m"]])
                    points = [above - d * R[:, 0] for d in np.linspace(g["approach_m"], 0.0, 5)]
                    points += [grasp + (above - grasp) * f for f in (0.5, 0.0)]
                    tau = approach_in_object_frame(R, points, T_inv)
                    yield tau[-1], tau

    def _lying_grasps(self, perceived, T_inv: np.ndarray) -> Iterator[tuple]:
        """Straight-down grasps of an object lying on the table (a pole that fell over): the
        fingers close across its long axis at points along it, the gripper comes down onto it."""
        g = self.settings.geometric_grasp
        axis = np.array([math.cos(perceived.yaw), math.sin(perceived.yaw), 0.0])
        half = float(np.max(perceived.half_extents[:2]))
        z = 0.5 * (perceived.floor() + perceived.top)
        for offset in g["lying_offsets"]:
            for flip in (0.0, math.pi):
                R = side_rotation(perceived.yaw + flip, math.pi / 2)
                grasp = perceived.centre[:2] + offset * half * axis[:2]
                grasp = np.array([grasp[0], grasp[1], z])
                rise = np.linspace(g["approach_m"], 0.0, 5)
                points = [grasp + np.array([0.0, 0.0, d]) for d in rise]
                tau = approach_in_object_frame(R, points, T_inv)
                yield tau[-1], tau

    def _arm_base(self, arm: str) -> np.ndarray:
        robot = self.world.robot
        layout = arm_layout(robot.model, cell_config(), arm)
        robot.set_configuration(self.scene.q)
        return robot.data.xpos[layout.base_body_id].copy()

    def ik(self, arm, obj, pose, grasp, tau) -> list[tuple[np.ndarray, dict]]:
        """The approach configuration (IK of tau's first pose, placed at `pose`) and the
        approach in joint space (IK along tau); nothing when unreachable or in collision."""
        T = pose_matrix(pose)
        world_poses = [Pose((T @ P)[:3, 3], orthonormal((T @ P)[:3, :3])) for P in tau]
        kin = arm_kinematics(arm)
        first = kin.ik(world_poses[0], self.scene.q[ARM_JOINTS[arm]])
        if not first.success:
            return []
        q = self.scene.q.copy()
        q[ARM_JOINTS[arm]] = first.q
        q[GRIPPER[arm]] = 1.0  # open
        if self.world.in_collision(q):
            return []
        path = [first.q]
        for P in world_poses[1:]:
            step = kin.ik(P, path[-1], restarts=0)
            if not step.success or np.max(np.abs(step.q - path[-1])) > 0.35:
                return []
            path.append(step.q)
        return [(first.q, {"approach": world_poses, "path": np.array(path)})]

    # -- placements -------------------------------------------------------------------------
    def sample_placement(self, obj: str, region: str) -> Iterator[tuple[np.ndarray]]:
        """Poses (x, y, z, yaw) of `obj` resting in `region`, clear of the other objects."""
        perceived = self.scene.objects.get(obj)
        if perceived is None or (region != "table" and region not in self.regions):
            return
        boxes = self.settings.placement_boxes
        if region in self.regions:  # centres inside the named region (as the scene graph reads On)
            r = self.regions[region]
            inset = self.settings.placement_clearance
            if r.container:  # let go of above it, the object must land inside its walls
                inset += float(np.max(perceived.half_extents[:2]))
            hx, hy = max(r.half_x - inset, 1e-3), max(r.half_y - inset, 1e-3)
            boxes = ({"x": (r.x - hx, r.x + hx), "y": (r.y - hy, r.y + hy)},)
        areas = np.array([(b["x"][1] - b["x"][0]) * (b["y"][1] - b["y"][0]) for b in boxes])
        for _ in range(self.settings.placement_attempts):
            if self.deadline.passed():
                return
            box = boxes[self.rng.choice(len(boxes), p=areas / areas.sum())]
            x = self.rng.uniform(*box["x"])
            y = self.rng.uniform(*box["y"])
            # an upright cylinder keeps its yaw (it is symmetric; its grasps stay valid)
            yaw = perceived.yaw if is_cylinder(obj) else self.rng.uniform(-math.pi / 2, math.pi / 2)
            # the frame's height above the object's floor is kept (a held object is lowered);
            # into a container it is let go of above the walls, onto the container's floor
            z = perceived.centre[2] - (perceived.floor() - TABLE_Z)
            if region in self.regions and self.regions[region].container:
                z += self.regions[region].z + self.settings.drop_height
            pose = np.array([x, y, z, yaw])
            if self._placement_clear(obj, pose):
                yield (pose,)

    def sample_level_placement(self, obj: str, region: str) -> Iterator[tuple[np.ndarray]]:
        """Level poses (x, y, z, yaw) on the table of `obj`, perceived leaning (its pitched
        frame, PerceivedObject.pitch): its centre moved along its axis toward its low end by
        level_shift, then by each further placement clearance, keeping its yaw, resting at its
        model's height (objects.yaml rest_z), each clear of the other objects as a placement
        is. Its raised end lay on a support (the tilted setups' bar, under the peg's raised
        half up to 58 mm from its centre; the peg's level footprint reaches 60 mm): set down
        where it lay, it would land on it. Nothing for an object not seen leaning, or another
        region than the table (the set-down is beside where it leaned)."""
        perceived = self.scene.objects.get(obj)
        if perceived is None or not perceived.pitch or region != "table":
            return
        axis = pose_matrix(perceived.pose)[:3, 0]
        if np.linalg.norm(axis[:2]) < 1e-6:
            return
        low = -math.copysign(1.0, float(axis[2])) * axis[:2] / np.linalg.norm(axis[:2])
        z = TABLE_Z + cell_config().objects[obj].rest_z
        for k in range(4):
            shift = self.settings.level_shift + k * self.settings.placement_clearance
            centre = perceived.centre[:2] + shift * low
            pose = np.array([centre[0], centre[1], z, perceived.yaw])
            if self._placement_clear(obj, pose):
                yield (pose,)

    def _placement_clear(self, obj: str, pose: np.ndarray) -> bool:
        moved = (
            self.scene.objects[obj]
            .shape_at(pose)
            .collision_object(self.settings.placement_clearance)
        )
        for name, other in self.scene.objects.items():
            if name == obj:
                continue
            result = fcl.CollisionResult()
            if fcl.collide(moved, other.shape().collision_object(), fcl.CollisionRequest(), result):
                return False
        return True

    def plan_joined_placement(
        self, _skill, arm, arm2, _ql, _qr, q, q2, obj, obj2, grasp, grasp2, region
    ) -> Iterator[tuple]:
        """Poses of a joined pair (obj held by `arm` at `grasp`, obj2 by arm2) resting on
        `region`, and both arms' straight carry there from (q, q2), where a skill that joined
        them leaves the arms: the pair keeps its orientation (a pure shift), each part's centre
        lands inside the region (inset by the placement clearance, as sample_placement's) and
        the lower part's floor joined_release above it, clear of the other objects, and IK
        follows the shift for both arms (svip.primitives.joined_carry). The executive carries
        the pair as it is held then (measured joints, the perceived parts)."""
        from svip.primitives import PrimitiveError, joined_carry

        poses = {}
        for name, a, qa, g in ((obj, arm, q, grasp), (obj2, arm2, q2, grasp2)):
            T = arm_kinematics(a).fk(np.asarray(qa, dtype=np.float64)).matrix @ np.linalg.inv(g)
            poses[name] = T
        if region in self.regions:
            r = self.regions[region]
            if r.container:
                return
            inset = self.settings.placement_clearance
            hx, hy = r.half_x - inset, r.half_y - inset
            boxes, surface = ({"x": (r.x - hx, r.x + hx), "y": (r.y - hy, r.y + hy)},), r.z
        elif region == "table":
            boxes, surface = self.settings.placement_boxes, TABLE_Z
        else:
            return
        objects = cell_config().objects
        centres = {n: T[:3, 3] for n, T in poses.items()}
        # each part's floor as it rests (lying as it is held: its rest_z below its centre)
        floor = min(float(centres[n][2]) - objects[n].rest_z for n in centres)
        dz = surface + self.settings.joined_release - floor
        offset = centres[obj2][:2] - centres[obj][:2]
        for _ in range(self.settings.placement_attempts):
            if self.deadline.passed():
                return
            box = boxes[self.rng.choice(len(boxes))]
            x, y = self.rng.uniform(*box["x"]), self.rng.uniform(*box["y"])
            x2, y2 = x + offset[0], y + offset[1]
            if not (box["x"][0] <= x2 <= box["x"][1] and box["y"][0] <= y2 <= box["y"][1]):
                continue
            shift = np.array([x - centres[obj][0], y - centres[obj][1], dz])
            placed = {
                n: np.r_[centres[n] + shift, math.atan2(T[1, 0], T[0, 0])] for n, T in poses.items()
            }
            if not all(self._clear_of_others(n, placed[n], set(placed)) for n in placed):
                continue
            try:
                paths = joined_carry({arm: q, arm2: q2}, shift)
            except PrimitiveError:
                continue
            yield placed[obj], placed[obj2], {"paths": paths, "shift": shift}

    def _clear_of_others(self, obj: str, pose: np.ndarray, besides: set[str]) -> bool:
        """`obj` at `pose` (its placement clearance around it) touches no perceived object but
        those `besides` (the parts of a pair touch each other)."""
        perceived = self.scene.objects.get(obj)
        if perceived is None:
            return False
        moved = perceived.shape_at(pose).collision_object(self.settings.placement_clearance)
        for name, other in self.scene.objects.items():
            if name in besides:
                continue
            result = fcl.CollisionResult()
            if fcl.collide(moved, other.shape().collision_object(), fcl.CollisionRequest(), result):
                return False
        return True

    # -- bimanual configurations ------------------------------------------------------------
    def sample_biop_conf(self, skill: str, hl: str, hr: str) -> Iterator[tuple]:
        """<q_pre, q_eff> of skill `skill` from that skill's q generator (each q_pre kept as
        a start of `skill`, for test-cfree-conf)."""
        models = self.models.of(skill)
        for batch in range(1000):
            if self.deadline.passed():
                return
            qs = models.sample_q(skill, self.settings.q_batch, self.seed * 1000 + batch)
            for q in qs:
                self._starts[(hl, _conf_key(q[0:6]))] = skill
                self._starts[(hr, _conf_key(q[6:12]))] = skill
                yield q[0:6], q[6:12], q[12:18], q[18:24]

    # -- motions ----------------------------------------------------------------------------
    def _full(self, arm: str, joints: np.ndarray, gripper: float) -> np.ndarray:
        q = self.scene.q.copy()
        q[ARM_JOINTS[arm]] = joints
        q[GRIPPER[arm]] = gripper
        return q

    def _motion_time(self) -> float:
        """A motion's time: what is left of the planning call (a motion cut by it fails, as
        the call does)."""
        return self.deadline.left()

    def plan_free_motion(self, arm: str, q1: np.ndarray, q2: np.ndarray) -> list[tuple]:
        start, goal = self._full(arm, q1, 1.0), self._full(arm, q2, 1.0)
        if (limit := self._motion_time()) <= 0:
            return []
        result = self.motion.plan(
            arm, start, goal, time_limit=limit, checks=self.settings.motion_checks
        )
        return [(result.path,)] if result.success else []

    def plan_holding_motion(self, arm, obj, grasp, q1, q2) -> list[tuple]:
        start, goal = self._full(arm, q1, 0.0), self._full(arm, q2, 0.0)
        perceived = self.scene.objects.get(obj)
        if perceived is None or (limit := self._motion_time()) <= 0:
            return []
        world = self.free_world
        world.set_obstacle(obj, self._held_shape(arm, start, perceived, grasp))
        try:
            world.attach(arm, obj, start)
            result = self.motion.plan(
                arm,
                start,
                goal,
                ignore=("table",),
                time_limit=limit,
                max_held_tilt=self.settings.carry_max_tilt,
                checks=self.settings.motion_checks,
            )
        finally:
            world.detach(arm)
            world.remove_obstacle(obj)
        return [(result.path,)] if result.success else []

    # -- tests ------------------------------------------------------------------------------
    def test_reachable(self, arm: str, obj: str, pose: np.ndarray) -> bool:
        """IsReachable(h, p): some grasp from above (within the configured tilt) reaches it."""
        key = (arm, obj, *np.round(pose, 3))
        if key not in self._reachable:
            self._reachable[key] = can_grasp_from_above(
                arm, np.asarray(pose[:3]), float(pose[3]), self.settings.reach_max_tilt
            )
        return self._reachable[key]

    def test_cfree_conf(self, arm: str, q: np.ndarray, obj: str, pose: np.ndarray) -> bool:
        """Arm `arm` at q, with what it holds there where q starts a skill (`start_holds`),
        keeps the configured clearance (a few millimetres: a physical check, the same at every
        configuration) from `obj` resting at `pose`. Whether a skill started
        at q keeps clear of an object over its whole motion is SafeBiOp's question (the
        learned validator, test_safe_biop), not a larger clearance here."""
        perceived = self.scene.objects.get(obj)
        if perceived is None:
            return True
        clearance = self.settings.conf_clearance
        world = self.free_world
        world.set_obstacle("probe", perceived.shape_at(np.asarray(pose)))
        # a skill's start is reached holding the skill's object (the transfer there): what
        # the arm holds keeps the clearance too. Without it the plan carried the socket to the
        # insertion's start against the standing pole it would move only after (unsafe,
        # development seeds 7002, 7015, 7018: the pole touched by the socket in the transfer)
        skill = self._starts.get((arm, _conf_key(q)))
        held = self.start_holds.get((skill, arm)) if skill is not None else None
        model = self.scene.objects.get(held[0]) if held is not None and held[0] != obj else None
        full = self._full(arm, q, 0.0 if model is not None else 1.0)
        try:
            if model is not None:
                world.set_obstacle("held", self._held_shape(arm, full, model, held[1]))
                world.attach(arm, "held", full)
            return world.clear_of(full, "probe", clearance, arm)
        finally:
            world.remove_obstacle("probe")
            if model is not None:
                world.detach(arm)

    def _held_shape(self, arm: str, q: np.ndarray, model, grasp: np.ndarray) -> Shape:
        """The perceived object's shape held by `arm` at q at `grasp` (the gripper in the
        object's frame)."""
        world = self.free_world
        world.robot.set_configuration(q)
        site = world.robot.data.site(world.cfg.site_name(arm))
        T_site = np.eye(4)
        T_site[:3, :3] = site.xmat.reshape(3, 3)
        T_site[:3, 3] = site.xpos
        kind, size, position, rotation = model.local_shape()
        T_obj = T_site @ np.linalg.inv(grasp)
        return Shape(kind, size, T_obj[:3, :3] @ position + T_obj[:3, 3], T_obj[:3, :3] @ rotation)

    def test_safe_biop(self, skill: str, ql: np.ndarray, qr: np.ndarray, obj: str, pose) -> bool:
        """SafeBiOp for one object: skill `skill`'s validator's predicted distance clears the
        margin."""
        perceived = self.scene.objects.get(obj)
        if perceived is None:
            return True
        shape = perceived.shape_at(np.asarray(pose))
        q = np.concatenate([ql, qr])[None, :]
        delta = self.models.of(skill).biop_distance(skill, q, shape.position, shape.feature)
        return bool(delta[0] > self.settings.safety_margin)


def _conf_key(q: np.ndarray) -> bytes:
    """A configuration as a dictionary key (the values the planner passes on, rounded)."""
    return np.round(np.asarray(q, dtype=np.float64), 6).tobytes()


__all__ = ["SViPStreams", "SkillModels", "StreamSettings"]
