"""The planning domain: motion primitives, one BiOperation per learned skill, derived predicates
and the streams that certify continuous parameters (PDDLStream style).

BiOperation of a skill a (paper Section III-A), built from its scene graphs:
  pre: PreGeom = Pr(G_pre), lifted (continuous values become parameters), plus
       (BiConf a ?q_l ?q_r ?q_l_eff ?q_r_eff)   the q generator's start/end configurations
       (SafeBiOp a h_l h_r ?q_l ?q_r)            con: no object in the way (derived, below)
       (BiHoldGrasp a h o ?g) for each (AtGrasp h o ?g) of G_pre: o held as the skill's
       demonstrations held it (test-biop-grasp; the roles come as (BiHolds a h o) facts)
  eff: (DoneBiOp a), and unless the demonstrations end in contact EffGeom: Pr(G_eff) against
       Pr(G_pre) (atoms only in G_eff are added, atoms only in G_pre deleted). An edge in both
       keeps its symbol when its value moved less than config `operators` tolerances.
SafeBiOp(a, h_l, h_r, q_l, q_r) holds when, for every object resting at a pose,
BiOpClear(a, q_l, q_r, o, p) was certified by the validator stream test-safe-biop:
  (UnsafeBiOp a ql qr) <- (BiStart a ql qr) (AtPose o p) (not (BiOpClear a ql qr o p))
  (SafeBiOp a hl hr ql qr) <- (BiArms a hl hr) (BiStart a ql qr) (not (UnsafeBiOp a ql qr))
An arm moves (transit, transfer) only to a configuration clear of every object resting at a
pose, as certified by test-cfree-conf:
  (UnsafeConf h q) <- (ReachConf h q) (AtPose o p) (not (CFreeConf h q o p))
  (UnsafeConf h q) <- (ReachConf h q) (OtherArm h h2) (PickedBy h2 o p) (not (CFreeConf h q o p))
(PickedBy h o p: h picked o at p and has not put it down yet; place and drop need it.)
Motion primitives: transit, transfer (arm moves, CanMove alternates with the other actions to
avoid move-move chains), pick, place (on a region that is not a container), drop (into a
container), place-level (a leaning object just picked, turned level in the air and set down on
the table beside where it leaned: it is neither carried nor put down otherwise while Leaning,
since carried as picked it slipped from the fingers). A handover through the table is place
on a region + pick by the other arm (both need Reachable); clearing an obstacle is pick +
transfer + place elsewhere.
Motions are sampled only between configurations that can follow each other: an empty hand
moves to a ReachConf (an IK approach, or a skill's start), a holding arm moves from the
GraspConf where it picked its object (IK certifies both), or from where a skill that ends with
a new grasp left it (sample-biop-grasp certifies that GraspConf, and the grasp's straight
approach for putting the object down). This keeps the optimistic problem small: not every pair
of configurations gets a motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from svip.scene_graph.graph import Edge
from svip.scene_graph.settings import OperatorParams
from svip.skills.predicates import GroundedGraph, Symbols, default_symbol, pr
from svip.skills.skill import Skill
from svip.strips.task import ActionSchema, Atom, Axiom, Literal, format_atom, is_variable

TYPES: dict[str, str | None] = {
    t: None for t in ("gripper", "obj", "region", "conf", "pose", "grasp", "traj", "skill")
}

_H, _O, _R = ("?h", "gripper"), ("?o", "obj"), ("?r", "region")
_Q, _P, _G, _T = ("?q", "conf"), ("?p", "pose"), ("?g", "grasp"), ("?t", "traj")
_A = ("?a", "skill")

PREDICATES: dict[str, tuple[tuple[str, str], ...]] = {
    # fluents
    "AtConf": (_H, _Q),
    "AtGrasp": (_H, _O, _G),
    "AtPose": (_O, _P),
    "HandEmpty": (_H,),
    "CanMove": (_H,),
    "On": (_O, _R),
    "In": (_R, _O),
    "Contact": (("?o1", "obj"), ("?o2", "obj")),
    "PickedBy": (_H, _O, _P),
    "DoneBiOp": (_A,),
    # o rests leaning (on a support under its raised end), as perception reads its cloud
    # (PerceivedObject.pitch): it is set down level before it is carried (place-level)
    "Leaning": (_O,),
    # static: given by the problem or certified by streams
    "Graspable": (_H, _O),
    "OtherArm": (_H, ("?h2", "gripper")),
    "Stackable": (_O, _R),
    "Container": (_R,),
    "Conf": (_H, _Q),
    "Pose": (_O, _P),
    "Grasp": (_H, _O, _G),
    "GraspTraj": (_H, _O, _G, ("?tau", "traj")),
    "Kin": (_H, _O, _P, _G, _Q, _T),
    "GraspConf": (_H, _O, _G, _Q),
    "ReachConf": (_H, _Q),
    "FreeMotion": (_H, ("?q1", "conf"), _T, ("?q2", "conf")),
    "HoldingMotion": (_H, _O, _G, ("?q1", "conf"), _T, ("?q2", "conf")),
    "Supported": (_O, _P, _R),
    "LevelPlacement": (_O, _P),  # p: o level on the table, off the support it leaned on
    "Reachable": (_H, _P),
    "BiArms": (_A, ("?hl", "gripper"), ("?hr", "gripper")),
    "BiStart": (_A, ("?ql", "conf"), ("?qr", "conf")),
    "BiConf": (_A, ("?ql", "conf"), ("?qr", "conf"), ("?ql2", "conf"), ("?qr2", "conf")),
    "BiOpClear": (_A, ("?ql", "conf"), ("?qr", "conf"), _O, _P),
    "CFreeConf": (_H, _Q, _O, _P),
    "BiObject": (_A, _H, _O),
    "BiGrasp": (_A, _H, _O, _G),
    "BiPlaced": (_A, _O),
    "BiPose": (_A, _O, _P),
    "BiHolds": (_A, _H, _O),
    "BiHoldGrasp": (_A, _H, _O, _G),
    # both arms, each holding one of two joined objects, set them down together on r
    "JoinedPlacement": (
        _H,
        _O,
        _G,
        _Q,
        ("?h2", "gripper"),
        ("?o2", "obj"),
        ("?g2", "grasp"),
        ("?q2", "conf"),
        _R,
        _P,
        ("?p2", "pose"),
        _T,
    ),
    # derived
    "Joined": (("?o1", "obj"), ("?o2", "obj")),
    "UnsafeConf": (_H, _Q),
    "UnsafeBiOp": (_A, ("?ql", "conf"), ("?qr", "conf")),
    "SafeBiOp": (_A, ("?hl", "gripper"), ("?hr", "gripper"), ("?ql", "conf"), ("?qr", "conf")),
}
DERIVED = ("UnsafeConf", "UnsafeBiOp", "SafeBiOp", "Joined")
# place-joined is in the domain of a skill that ends with its objects in contact (joined_actions)
PRIMITIVES = ("transit", "transfer", "pick", "place", "drop", "place-level", "place-joined")


@dataclass(frozen=True)
class StreamDecl:
    """A PDDLStream stream: a generator (outputs) or a test (no outputs)."""

    name: str
    inputs: tuple[str, ...]
    domain: tuple[Atom, ...]
    outputs: tuple[str, ...]
    certified: tuple[Atom, ...]
    description: str = field(default="", compare=False)

    @property
    def is_test(self) -> bool:
        return not self.outputs


@dataclass(frozen=True)
class DomainModel:
    name: str
    types: dict[str, str | None]
    constants: dict[str, str]
    predicates: dict[str, tuple[tuple[str, str], ...]]
    actions: tuple[ActionSchema, ...]
    axioms: tuple[Axiom, ...]
    streams: tuple[StreamDecl, ...]
    skills: tuple[Skill, ...] = field(default=(), compare=False)

    def action(self, name: str) -> ActionSchema:
        for a in self.actions:
            if a.name == name:
                return a
        raise KeyError(f"domain {self.name} has no action '{name}'")


def L(*atom: str) -> Literal:
    return Literal(tuple(atom))


def N(*atom: str) -> Literal:
    return Literal(tuple(atom), False)


# -- motion primitives ----------------------------------------------------------------------------
def primitive_actions() -> tuple[ActionSchema, ...]:
    q1, q2 = ("?q1", "conf"), ("?q2", "conf")
    transit = ActionSchema(
        "transit",
        (_H, q1, q2, _T),
        (
            L("AtConf", "?h", "?q1"),
            L("HandEmpty", "?h"),
            L("CanMove", "?h"),
            L("FreeMotion", "?h", "?q1", "?t", "?q2"),
            N("UnsafeConf", "?h", "?q2"),
        ),
        (("AtConf", "?h", "?q2"),),
        (("AtConf", "?h", "?q1"), ("CanMove", "?h")),
    )
    transfer = ActionSchema(
        "transfer",
        (_H, _O, _G, q1, q2, _T),
        (
            L("AtConf", "?h", "?q1"),
            L("AtGrasp", "?h", "?o", "?g"),
            L("CanMove", "?h"),
            L("HoldingMotion", "?h", "?o", "?g", "?q1", "?t", "?q2"),
            N("UnsafeConf", "?h", "?q2"),
            N("Leaning", "?o"),
        ),
        (("AtConf", "?h", "?q2"),),
        (("AtConf", "?h", "?q1"), ("CanMove", "?h")),
    )
    pick = ActionSchema(
        "pick",
        (_H, _O, _P, _R, _G, _Q, _T),
        (
            L("AtConf", "?h", "?q"),
            L("HandEmpty", "?h"),
            L("AtPose", "?o", "?p"),
            L("On", "?o", "?r"),
            L("Kin", "?h", "?o", "?p", "?g", "?q", "?t"),
            L("Reachable", "?h", "?p"),
        ),
        (("AtGrasp", "?h", "?o", "?g"), ("CanMove", "?h"), ("PickedBy", "?h", "?o", "?p")),
        (("AtPose", "?o", "?p"), ("HandEmpty", "?h"), ("On", "?o", "?r"), ("In", "?r", "?o")),
    )

    def put(name: str, container: bool) -> ActionSchema:
        pre = (
            L("AtConf", "?h", "?q"),
            L("AtGrasp", "?h", "?o", "?g"),
            L("Kin", "?h", "?o", "?p", "?g", "?q", "?t"),
            L("Supported", "?o", "?p", "?r"),
            L("Reachable", "?h", "?p"),
            L("Container", "?r") if container else N("Container", "?r"),
            L("PickedBy", "?h", "?o", "?p0"),
            N("Leaning", "?o"),
        )
        add = (("AtPose", "?o", "?p"), ("On", "?o", "?r"), ("HandEmpty", "?h"), ("CanMove", "?h"))
        if container:
            add += (("In", "?r", "?o"),)
        delete = (("AtGrasp", "?h", "?o", "?g"), ("PickedBy", "?h", "?o", "?p0"))
        return ActionSchema(name, (_H, _O, _P, _R, _G, _Q, _T, ("?p0", "pose")), pre, add, delete)

    # A leaning object just picked (the arm still where the pick left it: no transfer of a
    # Leaning object) is turned level in the air and set down on the table at a level
    # placement (sample-level-placement); the arm ends at the approach configuration q of the
    # set-down, as after a place, and the object no longer leans.
    place_level = ActionSchema(
        "place-level",
        (_H, _O, _P, _R, _G, q1, _Q, _T, ("?p0", "pose")),
        (
            L("AtConf", "?h", "?q1"),
            L("AtGrasp", "?h", "?o", "?g"),
            L("Leaning", "?o"),
            L("PickedBy", "?h", "?o", "?p0"),
            L("LevelPlacement", "?o", "?p"),
            L("Supported", "?o", "?p", "?r"),
            L("Kin", "?h", "?o", "?p", "?g", "?q", "?t"),
            L("Reachable", "?h", "?p"),
            N("Container", "?r"),
        ),
        (
            ("AtPose", "?o", "?p"),
            ("On", "?o", "?r"),
            ("HandEmpty", "?h"),
            ("CanMove", "?h"),
            ("AtConf", "?h", "?q"),
        ),
        (
            ("AtGrasp", "?h", "?o", "?g"),
            ("PickedBy", "?h", "?o", "?p0"),
            ("Leaning", "?o"),
            ("AtConf", "?h", "?q1"),
        ),
    )
    return transit, transfer, pick, put("place", False), put("drop", True), place_level


# place-joined's certificate's variables, in JoinedPlacement's order
JOINED_PLACEMENT = ("?h", "?o", "?g", "?q", "?h2", "?o2", "?g2", "?q2", "?r", "?p", "?p2", "?t")


def joined_actions() -> tuple[tuple[ActionSchema, ...], tuple[Axiom, ...]]:
    """What a skill that ends with its two objects in contact (the insertion: the peg in the
    socket, each arm holding one) brings to the domain: place-joined, both arms setting the
    joined pair down on a region together (a straight carry, then both let go), and Joined,
    Contact either way round (Pr(G) writes it in sorted order, the arms hold it in theirs).
    Neither arm may carry its part alone: the other holds the partner (and an inserted peg let
    go of falls out of the socket, docs/decisions.md)."""
    h2, o2, g2, q2, p2 = (
        ("?h2", "gripper"), ("?o2", "obj"), ("?g2", "grasp"), ("?q2", "conf"), ("?p2", "pose"),
    )  # fmt: skip
    place_joined = ActionSchema(
        "place-joined",
        (_H, _O, _G, _Q, h2, o2, g2, q2, _R, _P, p2, _T),
        (
            L("AtConf", "?h", "?q"),
            L("AtConf", "?h2", "?q2"),
            L("AtGrasp", "?h", "?o", "?g"),
            L("AtGrasp", "?h2", "?o2", "?g2"),
            L("Joined", "?o", "?o2"),
            N("Container", "?r"),
            L("JoinedPlacement", *JOINED_PLACEMENT),
        ),
        (
            ("AtPose", "?o", "?p"),
            ("AtPose", "?o2", "?p2"),
            ("On", "?o", "?r"),
            ("On", "?o2", "?r"),
            ("HandEmpty", "?h"),
            ("HandEmpty", "?h2"),
        ),
        (("AtGrasp", "?h", "?o", "?g"), ("AtGrasp", "?h2", "?o2", "?g2")),
    )
    o1 = ("?o1", "obj")
    joined = tuple(
        Axiom(("Joined", "?o1", "?o2"), (o1, o2), (L("Contact", *pair),))
        for pair in (("?o1", "?o2"), ("?o2", "?o1"))
    )
    return (place_joined,), joined


def joins(skill: Skill) -> tuple[str, str] | None:
    """The two objects a skill leaves joined: those its arms hold at its start when it ends
    with them in contact (sorted, as Pr(G) writes Contact); None for any other skill."""
    if not skill.ends_in_contact:
        return None
    held = sorted(a[2] for a in pr(skill.g_pre, Symbols("?")).atoms if a[0] == "AtGrasp")
    return (held[0], held[1]) if len(held) == 2 else None


def safety_axioms() -> tuple[Axiom, ...]:
    ql, qr = ("?ql", "conf"), ("?qr", "conf")
    unsafe_conf = Axiom(
        ("UnsafeConf", "?h", "?q"),
        (_H, _Q, _O, _P),
        (
            L("ReachConf", "?h", "?q"),
            L("AtPose", "?o", "?p"),
            N("CFreeConf", "?h", "?q", "?o", "?p"),
        ),
    )
    # an object just picked is still about where it was until it is put down elsewhere: the
    # other arm keeps clear of it there
    unsafe_held = Axiom(
        ("UnsafeConf", "?h", "?q"),
        (_H, _Q, ("?h2", "gripper"), _O, _P),
        (
            L("ReachConf", "?h", "?q"),
            L("OtherArm", "?h", "?h2"),
            L("PickedBy", "?h2", "?o", "?p"),
            N("CFreeConf", "?h", "?q", "?o", "?p"),
        ),
    )
    unsafe = Axiom(
        ("UnsafeBiOp", "?a", "?ql", "?qr"),
        (_A, ql, qr, _O, _P),
        (
            L("BiStart", "?a", "?ql", "?qr"),
            L("AtPose", "?o", "?p"),
            N("BiOpClear", "?a", "?ql", "?qr", "?o", "?p"),
        ),
    )
    safe = Axiom(
        ("SafeBiOp", "?a", "?hl", "?hr", "?ql", "?qr"),
        (_A, ("?hl", "gripper"), ("?hr", "gripper"), ql, qr),
        (
            L("BiArms", "?a", "?hl", "?hr"),
            L("BiStart", "?a", "?ql", "?qr"),
            N("UnsafeBiOp", "?a", "?ql", "?qr"),
        ),
    )
    return unsafe_conf, unsafe_held, unsafe, safe


# -- BiOperations -------------------------------------------------------------------------------
def _same_value(kind: str, a: np.ndarray, b: np.ndarray, tol: OperatorParams) -> bool:
    if kind == "conf":
        return bool(np.max(np.abs(a - b)) < tol.same_configuration_rad)
    return bool(np.linalg.norm(a[:3] - b[:3]) < tol.same_position_m)


def _eff_grounding(skill: Skill, pre: GroundedGraph, tol: OperatorParams) -> GroundedGraph:
    """Pr(G_eff) lifted, reusing G_pre's symbol for an edge whose value did not move."""
    pre_name, eff_name = default_symbol(Symbols("?")), default_symbol(Symbols("?", "_eff"))

    def name(edge: Edge, kind: str, value: np.ndarray) -> str:
        same = pre_name(edge, kind, value)
        if same in pre.values and _same_value(kind, pre.values[same][1], value, tol):
            return same
        return eff_name(edge, kind, value)

    assert skill.g_eff is not None
    return pr(skill.g_eff, containers=frozenset(), symbol_for=name)


def _arm_conf(g: GroundedGraph, arm: str, where: str) -> str:
    for atom in g.atoms:
        if atom[0] == "AtConf" and atom[1] == arm:
            return atom[2]
    raise ValueError(f"{where}: no AtConf of arm '{arm}'")


def bimanual_operator(
    skill: Skill, tol: OperatorParams, containers: frozenset[str] = frozenset()
) -> ActionSchema:
    """The BiOperation of a skill (see the module docstring)."""
    if skill.name in PRIMITIVES:
        raise ValueError(f"skill name '{skill.name}' clashes with a motion primitive")
    hl, hr = skill.arms
    pre = pr(skill.g_pre, Symbols("?"), containers)
    ql, qr = _arm_conf(pre, hl, f"skill {skill.name} G_pre"), _arm_conf(pre, hr, "G_pre")
    add: set[Atom] = {("DoneBiOp", skill.name)}
    delete: set[Atom] = set()
    params = {s: t for s, (t, _) in pre.values.items()}
    extra: list[Literal] = []
    if skill.ends_in_contact:
        ql2, qr2 = f"?q_{hl}_eff", f"?q_{hr}_eff"
        params.update({ql2: "conf", qr2: "conf"})
        # the arms are where the skill leaves them, each still holding its part, the parts in
        # contact (joined): neither moves alone after it, both may set the pair down together
        # (place-joined)
        add |= {("AtConf", hl, ql2), ("AtConf", hr, qr2)}
        delete |= {("AtConf", hl, ql), ("AtConf", hr, qr)}
        if (pair := joins(skill)) is not None:
            add.add(("Contact", *pair))
    else:
        eff = _eff_grounding(skill, pre, tol)
        ql2, qr2 = _arm_conf(eff, hl, "G_eff"), _arm_conf(eff, hr, "G_eff")
        # sample-biop-conf certifies BiConf with four new configurations, so BiConf takes an
        # end configuration of its own for an arm that G_eff leaves where it was (the handoff's
        # taker only closes its fingers); that arm's AtConf does not change
        if ql2 == ql:
            ql2 = f"?q_{hl}_eff"
            params[ql2] = "conf"
        if qr2 == qr:
            qr2 = f"?q_{hr}_eff"
            params[qr2] = "conf"
        add |= eff.atoms - pre.atoms
        delete |= pre.atoms - eff.atoms
        for sym, (kind, _) in eff.values.items():
            params.setdefault(sym, kind)
        extra = _new_value_facts(skill, pre, eff)
        # a skill is not a motion of one arm: after it either arm may move (CanMove alternates
        # with the motions, and the arm that moved into the skill's start had spent it). A
        # skill that ends in contact leaves the arms joined, and neither moves alone after it.
        add |= {("CanMove", hl), ("CanMove", hr)}
        # an object handed from one arm to the other is PickedBy the taker from then on (where
        # the giver picked it): the taker may put it down (place and drop need it), and the
        # giver's arm no longer keeps clear of where it was
        for giver, taker, obj in _handovers(pre, eff):
            picked = f"?p_{obj}_picked"
            params[picked] = "pose"
            extra.append(L("PickedBy", giver, obj, picked))
            add.add(("PickedBy", taker, obj, picked))
            delete.add(("PickedBy", giver, obj, picked))
    # the skill starts only with its objects held as its demonstrations held them (its policy
    # saw no other grasps): certified by test-biop-grasp
    held = [
        L("BiHoldGrasp", skill.name, a[1], a[2], a[3])
        for a in sorted(pre.atoms)
        if a[0] == "AtGrasp"
    ]
    precondition = (
        *(L(*a) for a in sorted(pre.atoms)),
        *held,
        L("BiConf", skill.name, ql, qr, ql2, qr2),
        L("SafeBiOp", skill.name, hl, hr, ql, qr),
        *extra,
    )
    return ActionSchema(
        skill.name,
        tuple(sorted(params.items())),
        precondition,
        tuple(sorted(add)),
        tuple(sorted(delete)),
    )


def _handovers(pre: GroundedGraph, eff: GroundedGraph) -> list[tuple[str, str, str]]:
    """(giver, taker, object) of each object that G_pre has one arm hold and G_eff the other."""
    held_before = {a[2]: a[1] for a in pre.atoms if a[0] == "AtGrasp"}
    return sorted(
        (held_before[a[2]], a[1], a[2])
        for a in eff.atoms
        if a[0] == "AtGrasp" and a[2] in held_before and held_before[a[2]] != a[1]
    )


def _new_value_facts(skill: Skill, pre: GroundedGraph, eff: GroundedGraph) -> list[Literal]:
    """Grasps and poses that only G_eff has are bound by the skill's own generators."""
    out = []
    for atom in sorted(eff.atoms - pre.atoms):
        if atom[0] == "AtGrasp" and atom[3] not in pre.values:
            out.append(L("BiGrasp", skill.name, atom[1], atom[2], atom[3]))
        elif atom[0] == "AtPose" and atom[2] not in pre.values:
            out.append(L("BiPose", skill.name, atom[1], atom[2]))
    return out


def start_grasp_roles(model: DomainModel) -> set[tuple[str, str, str]]:
    """(skill, arm, object) of every object a skill starts holding (its BiHoldGrasp)."""
    return {
        (x.atom[1], x.atom[2], x.atom[3])
        for action in model.actions
        for x in action.precondition
        if x.atom[0] == "BiHoldGrasp" and x.positive
    }


# -- streams --------------------------------------------------------------------------------------
def stream_declarations(
    skills: tuple[Skill, ...] = (), actions: tuple[ActionSchema, ...] = ()
) -> tuple[StreamDecl, ...]:
    S = StreamDecl
    streams = [
        S(
            "sample-grasp",
            ("?h", "?o"),
            (("Graspable", "?h", "?o"),),
            ("?g", "?tau"),
            (("Grasp", "?h", "?o", "?g"), ("GraspTraj", "?h", "?o", "?g", "?tau")),
            "contacting pose g_o and object-centric trajectory tau_o from the generator "
            "conditioned on the object's cloud C_o",
        ),
        S(
            "ik",
            ("?h", "?o", "?p", "?g", "?tau"),
            (("Pose", "?o", "?p"), ("GraspTraj", "?h", "?o", "?g", "?tau")),
            ("?q", "?t"),
            (
                ("Kin", "?h", "?o", "?p", "?g", "?q", "?t"),
                ("Conf", "?h", "?q"),
                ("GraspConf", "?h", "?o", "?g", "?q"),
                ("ReachConf", "?h", "?q"),
            ),
            "inverse kinematics of tau_o placed at pose p: the approach configuration q and the "
            "joint-space approach t",
        ),
        S(
            "sample-placement",
            ("?o", "?r"),
            (("Stackable", "?o", "?r"),),
            ("?p",),
            (("Pose", "?o", "?p"), ("Supported", "?o", "?p", "?r")),
            "a stable pose of o in region r",
        ),
        S(
            "sample-biop-conf",
            ("?a", "?hl", "?hr"),
            (("BiArms", "?a", "?hl", "?hr"),),
            ("?ql", "?qr", "?ql2", "?qr2"),
            (
                ("BiConf", "?a", "?ql", "?qr", "?ql2", "?qr2"),
                ("BiStart", "?a", "?ql", "?qr"),
                ("Conf", "?hl", "?ql"),
                ("Conf", "?hr", "?qr"),
                ("Conf", "?hl", "?ql2"),
                ("Conf", "?hr", "?qr2"),
                ("ReachConf", "?hl", "?ql"),
                ("ReachConf", "?hr", "?qr"),
            ),
            "start and end configurations q_pre, q_eff of skill a from the q generator",
        ),
        S(
            "plan-free-motion",
            ("?h", "?q1", "?q2"),
            (("Conf", "?h", "?q1"), ("ReachConf", "?h", "?q2")),
            ("?t",),
            (("FreeMotion", "?h", "?q1", "?t", "?q2"),),
            "collision-free joint path (OMPL) of an empty gripper's arm to where it picks or "
            "starts a skill",
        ),
        S(
            "plan-holding-motion",
            ("?h", "?o", "?g", "?q1", "?q2"),
            (("GraspConf", "?h", "?o", "?g", "?q1"), ("ReachConf", "?h", "?q2")),
            ("?t",),
            (("HoldingMotion", "?h", "?o", "?g", "?q1", "?t", "?q2"),),
            "collision-free joint path (OMPL) of an arm holding o at grasp g, from where it "
            "picked o",
        ),
        S(
            "test-reachable",
            ("?h", "?o", "?p"),
            (("Graspable", "?h", "?o"), ("Pose", "?o", "?p")),
            (),
            (("Reachable", "?h", "?p"),),
            "IsReachable(h, p)",
        ),
        S(
            "test-cfree-conf",
            ("?h", "?q", "?o", "?p"),
            (("ReachConf", "?h", "?q"), ("Pose", "?o", "?p")),
            (),
            (("CFreeConf", "?h", "?q", "?o", "?p"),),
            "arm h at q stays clear of o resting at p",
        ),
        S(
            "test-safe-biop",
            ("?a", "?ql", "?qr", "?o", "?p"),
            (("BiStart", "?a", "?ql", "?qr"), ("Pose", "?o", "?p")),
            (),
            (("BiOpClear", "?a", "?ql", "?qr", "?o", "?p"),),
            "the validator xi: skill a started at (ql, qr) stays clear of o at p",
        ),
    ]
    precondition_preds = {x.atom[0] for a in actions for x in a.precondition}
    if "BiGrasp" in precondition_preds:
        streams.append(
            S(
                "sample-biop-grasp",
                ("?a", "?h", "?o"),
                (("BiObject", "?a", "?h", "?o"),),
                ("?g", "?tau"),
                (
                    ("BiGrasp", "?a", "?h", "?o", "?g"),
                    ("Grasp", "?h", "?o", "?g"),
                    ("GraspTraj", "?h", "?o", "?g", "?tau"),
                ),
                "the grasp g a skill ends with (a handoff's receiving gripper) and a straight "
                "approach tau onto it (to put the object down afterwards)",
            )
        )
        # A test, not a generator, so that no level of optimistic outputs is added: the chain
        # sample-biop-conf, sample-biop-grasp, ik, plan-holding-motion would need four, and
        # the search over the optimistic problem grew tenfold with them.
        streams.append(
            S(
                "test-biop-end-conf",
                ("?a", "?h", "?o", "?g", "?ql", "?qr", "?ql2", "?qr2"),
                (
                    ("BiGrasp", "?a", "?h", "?o", "?g"),
                    ("BiConf", "?a", "?ql", "?qr", "?ql2", "?qr2"),
                ),
                (),
                tuple(("GraspConf", "?h", "?o", "?g", q) for q in ("?ql", "?qr", "?ql2", "?qr2")),
                "h holds o at its end grasp g at the skill's configurations, so it may carry o "
                "on from where the skill leaves it (a GraspConf at the other arm's "
                "configuration never meets an AtConf of h)",
            )
        )
    if "JoinedPlacement" in precondition_preds:
        streams.append(
            S(
                "plan-joined-placement",
                ("?a", "?h", "?h2", "?ql", "?qr", "?q", "?q2", "?o", "?o2", "?g", "?g2", "?r"),
                (
                    ("BiArms", "?a", "?h", "?h2"),
                    ("BiConf", "?a", "?ql", "?qr", "?q", "?q2"),
                    ("BiHolds", "?a", "?h", "?o"),
                    ("BiHolds", "?a", "?h2", "?o2"),
                    ("Grasp", "?h", "?o", "?g"),
                    ("Grasp", "?h2", "?o2", "?g2"),
                    ("Stackable", "?o", "?r"),
                ),
                ("?p", "?p2", "?t"),
                # its poses feed no other stream (no Pose fact): the chain of generators,
                # and with it the search depth of every plan with the insertion, stays 3
                (("JoinedPlacement", *JOINED_PLACEMENT),),
                "poses p, p2 of the joined pair resting on region r and both arms' straight "
                "carry t there from where skill a leaves them (q, q2), by IK",
            )
        )
    if "BiHoldGrasp" in precondition_preds:
        streams.append(
            S(
                "test-biop-grasp",
                ("?a", "?h", "?o", "?g"),
                (("BiHolds", "?a", "?h", "?o"), ("Grasp", "?h", "?o", "?g")),
                (),
                (("BiHoldGrasp", "?a", "?h", "?o", "?g"),),
                "skill a can start with h holding o at grasp g: as its demonstrations held o",
            )
        )
    if "BiPose" in precondition_preds:
        streams.append(
            S(
                "sample-biop-pose",
                ("?a", "?o"),
                (("BiPlaced", "?a", "?o"),),
                ("?p",),
                (("BiPose", "?a", "?o", "?p"), ("Pose", "?o", "?p")),
                "the resting pose a skill leaves an object at",
            )
        )
    # last, so that the streams before it keep their order (and flat scenes their plans): a
    # leaning object's level set-down pose (place-level); Leaning holds only in the initial
    # state, so its instances are those of the objects perceived leaning there
    streams.append(
        S(
            "sample-level-placement",
            ("?o", "?r"),
            (("Leaning", "?o"), ("Stackable", "?o", "?r")),
            ("?p",),
            (("Pose", "?o", "?p"), ("Supported", "?o", "?p", "?r"), ("LevelPlacement", "?o", "?p")),
            "a level pose of leaning o on region r, shifted along its axis toward its low end "
            "off the support under its raised end, clear of the other objects",
        )
    )
    return tuple(streams)


# -- the domain -----------------------------------------------------------------------------------
def _constants(skills: tuple[Skill, ...], table: str) -> dict[str, str]:
    """The table, every skill, its arms, its objects and the regions its graphs mention."""
    constants = {table: "region"}
    for s in skills:
        constants[s.name] = "skill"
        constants.update(dict.fromkeys(s.arms, "gripper"))
        constants.update(dict.fromkeys(s.objects, "obj"))
        for g in (s.g_pre, s.g_eff):
            if g is not None:
                entities = pr(g).entities
                for atom in pr(g).atoms:
                    constants.update({t: entities[t] for t in atom[1:] if t in entities})
    return constants


def build_domain(
    skills: tuple[Skill, ...] | list[Skill] = (),
    tolerances: OperatorParams | None = None,
    name: str = "svip",
    table: str = "table",
    containers: frozenset[str] = frozenset(),
) -> DomainModel:
    """The domain: primitives, one BiOperation per skill, the safety axioms and the streams."""
    tol = tolerances or OperatorParams(same_position_m=0.01, same_configuration_rad=0.05)
    skills = tuple(skills)
    names = [s.name for s in skills]
    if len(set(names)) != len(names):
        raise ValueError(f"two skills with the same name: {names}")
    joined, joined_axioms = joined_actions() if any(joins(s) for s in skills) else ((), ())
    actions = (
        primitive_actions() + joined + tuple(bimanual_operator(s, tol, containers) for s in skills)
    )
    model = DomainModel(
        name,
        dict(TYPES),
        _constants(skills, table),
        dict(PREDICATES),
        actions,
        safety_axioms() + joined_axioms,
        stream_declarations(skills, actions),
        skills,
    )
    check_domain(model)
    return model


def _check_atom(atom: Atom, types_of: dict[str, str], model: DomainModel, where: str) -> None:
    sig = model.predicates.get(atom[0])
    if sig is None:
        raise ValueError(f"{where}: unknown predicate '{atom[0]}' in {format_atom(atom)}")
    if len(sig) != len(atom) - 1:
        raise ValueError(
            f"{where}: {atom[0]} takes {len(sig)} arguments, "
            f"{format_atom(atom)} has {len(atom) - 1}"
        )
    for term, (_, wanted) in zip(atom[1:], sig, strict=True):
        have = types_of.get(term) if is_variable(term) else model.constants.get(term)
        if have is None:
            raise ValueError(f"{where}: '{term}' in {format_atom(atom)} is not declared")
        if have != wanted:
            raise ValueError(f"{where}: '{term}' is a {have}, {atom[0]} wants a {wanted}")


def stream_variable_types(stream: StreamDecl, model: DomainModel) -> dict[str, str]:
    """Types of a stream's variables, from where they appear in its facts (must agree)."""
    types: dict[str, str] = {}
    for atom in (*stream.domain, *stream.certified):
        sig = model.predicates.get(atom[0])
        if sig is None or len(sig) != len(atom) - 1:
            raise ValueError(f"stream {stream.name}: bad fact {format_atom(atom)}")
        for term, (_, t) in zip(atom[1:], sig, strict=True):
            if types.setdefault(term, t) != t:
                raise ValueError(f"stream {stream.name}: {term} used as {types[term]} and {t}")
    return types


def check_domain(model: DomainModel) -> None:
    """Every atom uses a declared predicate with the right arity and argument types."""
    for a in model.actions:
        types_of = dict(a.parameters)
        for x in a.precondition:
            _check_atom(x.atom, types_of, model, f"action {a.name}")
        for atom in (*a.add, *a.delete):
            _check_atom(atom, types_of, model, f"action {a.name}")
    for ax in model.axioms:
        types_of = dict(ax.parameters)
        for atom in (ax.head, *(b.atom for b in ax.body)):
            _check_atom(atom, types_of, model, f"derived {ax.head[0]}")
    for s in model.streams:
        types_of = stream_variable_types(s, model)
        declared = set(s.inputs) | set(s.outputs)
        for atom in (*s.domain, *s.certified):
            missing = [t for t in atom[1:] if is_variable(t) and t not in declared]
            if missing:
                raise ValueError(f"stream {s.name}: {missing} neither input nor output")
            _check_atom(atom, types_of, model, f"stream {s.name}")
        unbound = [v for v in s.inputs if not any(v in atom for atom in s.domain)]
        if unbound:
            raise ValueError(f"stream {s.name}: inputs {unbound} not in its domain facts")
