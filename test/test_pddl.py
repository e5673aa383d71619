"""Skills as PDDL: the generated domain and streams parse with the `pddl` package, Pr(G) and the
BiOperation (PreGeom / EffGeom / DoneBiOp / SafeBiOp), problems from a scene graph, and
hand-written problems over the generated domain solved (or proven unsolvable) by the search."""

from __future__ import annotations

import time
from collections import Counter

import numpy as np
import pytest
from demo_synth import synthetic_demo
from pddl.parser.domain import DomainParser
from pddl.parser.plan import PlanParser
from pddl.parser.problem import ProblemParser

from svip.scene_graph import (
    AT_CONF,
    AT_GRASP,
    Edge,
    GraphNode,
    SceneGraph,
    SceneGraphBuilder,
    build_sequence,
    load_scene_graph_config,
    segment,
)
from svip.scene_graph.poses import object_pose
from svip.skills import (
    PddlSyntaxError,
    Skill,
    build_domain,
    collect_skills,
    parse_goal,
    parse_streams,
    problem_from_graph,
    render_domain,
    render_problem,
    render_streams,
    streams_as_domain,
    write_domain_files,
)
from svip.strips.search import solve, validate_plan
from svip.strips.task import from_pddl

CFG = load_scene_graph_config()
PAPER_STREAMS = {
    "sample-grasp",
    "ik",
    "sample-biop-conf",
    "sample-placement",
    "plan-free-motion",
    "plan-holding-motion",
    "test-reachable",
    "test-safe-biop",
    "test-biop-grasp",
    "test-cfree-conf",
}


@pytest.fixture(scope="module")
def demo():
    obs = synthetic_demo(11)
    seq = build_sequence(obs, SceneGraphBuilder(CFG))
    return seq, segment(seq, obs, CFG)


@pytest.fixture(scope="module")
def model(demo):
    return build_domain(collect_skills({"demo11": demo[1]}), CFG.operators)


def schema_set(actions):
    return {
        (
            a.name,
            tuple(a.parameters),
            frozenset(a.precondition),
            frozenset(a.add),
            frozenset(a.delete),
        )
        for a in actions
    }


# -- the domain and the streams ------------------------------------------------------------------
def test_domain_parses_and_round_trips(model, tmp_path):
    text = render_domain(model)
    domain = DomainParser()(text)
    assert {str(a.name) for a in domain.actions} == {
        "transit",
        "transfer",
        "pick",
        "place",
        "drop",
        # a leaning object is set down level before it is carried (every domain has it)
        "place-level",
        # the insertion ends with its parts joined: its domain has both arms set them down
        "place-joined",
        "insert",
    }
    assert set(dict(domain.types)) == {
        "gripper",
        "obj",
        "region",
        "conf",
        "pose",
        "grasp",
        "traj",
        "skill",
    }
    derived = {str(p.predicate.name) for p in domain.derived_predicates}
    assert derived == {"UnsafeConf", "UnsafeBiOp", "SafeBiOp", "Joined"}
    empty = ProblemParser()("(define (problem p) (:domain svip) (:init) (:goal (DoneBiOp insert)))")
    task = from_pddl(domain, empty)
    assert schema_set(task.actions) == schema_set(model.actions)
    assert set(task.axioms) == set(model.axioms)
    domain_path, stream_path = write_domain_files(model, tmp_path)
    assert domain_path.read_text() == text and stream_path.read_text() == render_streams(model)


def test_streams_parse(model):
    text = render_streams(model)
    assert parse_streams(text) == list(model.streams)
    # the insertion's parts end joined: its domain carries them down together; a leaning
    # object's level set-down pose (place-level) is in every domain
    streams = PAPER_STREAMS | {"plan-joined-placement", "sample-level-placement"}
    assert {s.name for s in model.streams} == streams
    as_domain = DomainParser()(streams_as_domain(model))
    assert {str(a.name) for a in as_domain.actions} == streams
    tests = {s.name for s in model.streams if s.is_test}
    assert tests == {"test-reachable", "test-safe-biop", "test-cfree-conf", "test-biop-grasp"}
    for bad in ["(define (stream s) (:stream x :inputs (?a)))", "(define (stream s)"]:
        with pytest.raises(PddlSyntaxError):
            parse_streams(bad)


def test_insertion_bioperation(model):
    insert = model.action("insert")
    pre = {str(x) for x in insert.precondition}
    assert pre == {
        "(AtConf left ?q_left)",
        "(AtConf right ?q_right)",
        "(AtGrasp left socket ?g_left_socket)",
        "(AtGrasp right peg ?g_right_peg)",
        "(BiHoldGrasp insert left socket ?g_left_socket)",
        "(BiHoldGrasp insert right peg ?g_right_peg)",
        "(BiConf insert ?q_left ?q_right ?q_left_eff ?q_right_eff)",
        "(SafeBiOp insert left right ?q_left ?q_right)",
    }
    # the demonstrations end in contact: the arms stay where the skill leaves them, holding
    # the parts, which are in contact (joined: place-joined may set them down together)
    assert set(insert.add) == {
        ("DoneBiOp", "insert"),
        ("AtConf", "left", "?q_left_eff"),
        ("AtConf", "right", "?q_right_eff"),
        ("Contact", "peg", "socket"),
    }
    assert set(insert.delete) == {("AtConf", "left", "?q_left"), ("AtConf", "right", "?q_right")}
    assert not any(a[0] == "CanMove" for a in insert.add)  # neither arm moves alone after it
    assert model.constants["insert"] == "skill" and model.constants["peg"] == "obj"


def handoff_skill() -> Skill:
    """Right hands o1 to left (the paper's Object Handoff), ending apart: EffGeom exists."""
    nodes = (
        GraphNode("table", "region"),
        GraphNode("left", "gripper"),
        GraphNode("right", "gripper"),
        GraphNode("o1", "object"),
    )
    at = object_pose(np.zeros(3), 0.0)

    def graph(holders, q_left, q_right):
        edges = [
            Edge("table", "left", AT_CONF, configuration=np.full(6, q_left)),
            Edge("table", "right", AT_CONF, configuration=np.full(6, q_right)),
        ]
        edges += [Edge(h, "o1", AT_GRASP, pose=at) for h in holders]
        return SceneGraph(nodes, tuple(edges))

    return Skill(
        "handoff",
        ("left", "right"),
        ("o1",),
        graph(["right"], 0.0, 0.0),
        graph(["left", "right"], 0.3, 0.3),
        graph(["left"], 0.5, 0.0),
    )


def test_handoff_effect_geometry():
    m = build_domain([handoff_skill()], CFG.operators)
    a = m.action("handoff")
    assert set(a.add) == {
        ("AtGrasp", "left", "o1", "?g_left_o1_eff"),
        ("HandEmpty", "right"),
        ("AtConf", "left", "?q_left_eff"),
        ("DoneBiOp", "handoff"),
        # the taker may put o1 down afterwards (place and drop need PickedBy), and either arm
        # may move on
        ("PickedBy", "left", "o1", "?p_o1_picked"),
        ("CanMove", "left"),
        ("CanMove", "right"),
    }
    assert set(a.delete) == {
        ("AtGrasp", "right", "o1", "?g_right_o1"),
        ("HandEmpty", "left"),
        ("AtConf", "left", "?q_left"),
        ("PickedBy", "right", "o1", "?p_o1_picked"),
    }
    pre = {str(x) for x in a.precondition}
    assert "(AtGrasp right o1 ?g_right_o1)" in pre and "(HandEmpty left)" in pre
    assert "(PickedBy right o1 ?p_o1_picked)" in pre
    # the right arm did not move: it stays at its start configuration, but BiConf takes an end
    # configuration of its own (sample-biop-conf certifies four new ones; with ?q_right twice
    # the precondition could never hold)
    assert "(BiConf handoff ?q_left ?q_right ?q_left_eff ?q_right_eff)" in pre
    assert not any(a[0] == "AtConf" and a[1] == "right" for a in (*a.add, *a.delete))
    assert "(BiGrasp handoff left o1 ?g_left_o1_eff)" in pre
    streams = {s.name: s for s in m.streams}
    # the end grasp comes with an approach (to put o1 down), and a test certifies it held at
    # the skill's configurations (GraspConf: the taker may carry o1 on from where it is left);
    # a test, so that no level of optimistic outputs is added to the search
    end_grasp, end_conf = streams["sample-biop-grasp"], streams["test-biop-end-conf"]
    assert end_grasp.outputs == ("?g", "?tau") and end_conf.is_test
    assert ("GraspTraj", "?h", "?o", "?g", "?tau") in end_grasp.certified
    assert ("GraspConf", "?h", "?o", "?g", "?ql") in end_conf.certified
    DomainParser()(render_domain(m))
    DomainParser()(streams_as_domain(m))


# -- hand-written problems over the generated domain ---------------------------------------------
def problem(name: str, objects: dict[str, str], init: list[str], goal: str) -> str:
    by_type: dict[str, list[str]] = {}
    for o, t in objects.items():
        by_type.setdefault(t, []).append(o)
    decl = " ".join(f"{' '.join(v)} - {t}" for t, v in by_type.items())
    facts = "\n    ".join(init)
    return (
        f"(define (problem {name}) (:domain svip)\n  (:objects {decl})\n"
        f"  (:init\n    {facts})\n  (:goal {goal}))\n"
    )


def typed(**groups: str) -> dict[str, str]:
    return {name: t for t, names in groups.items() for name in names.split()}


ID_OBJECTS = typed(
    conf="q0_left q0_right qg_left qg_right qpre_left qpre_right qeff_left qeff_right",
    pose="p0_socket p0_peg",
    grasp="g_socket g_peg",
    traj="tau_socket tau_peg tl1 tl2 tl3 tr1 tr2 tr3",
)
ID_INIT = [
    "(AtConf left q0_left) (AtConf right q0_right) (HandEmpty left) (HandEmpty right)",
    "(CanMove left) (CanMove right)",
    "(AtPose socket p0_socket) (On socket table) (AtPose peg p0_peg) (On peg table)",
    "(Graspable left socket) (Graspable right peg) (Graspable left peg) (Graspable right socket)",
    "(Grasp left socket g_socket) (Grasp right peg g_peg)",
    "(GraspTraj left socket g_socket tau_socket) (GraspTraj right peg g_peg tau_peg)",
    "(Kin left socket p0_socket g_socket qg_left tl2) (Kin right peg p0_peg g_peg qg_right tr2)",
    "(FreeMotion left q0_left tl1 qg_left) (FreeMotion right q0_right tr1 qg_right)",
    "(HoldingMotion left socket g_socket qg_left tl3 qpre_left)",
    "(HoldingMotion right peg g_peg qg_right tr3 qpre_right)",
    "(BiArms insert left right) (BiStart insert qpre_left qpre_right)",
    "(BiConf insert qpre_left qpre_right qeff_left qeff_right)",
    "(BiHoldGrasp insert left socket g_socket) (BiHoldGrasp insert right peg g_peg)",
]


def solve_text(text: str, model, **kw):
    task = from_pddl(DomainParser()(render_domain(model)), ProblemParser()(text))
    return task, solve(task, **kw)


def test_hand_written_id_problem_is_solved(model):
    text = problem(
        "insert-id",
        ID_OBJECTS,
        [*ID_INIT, "(Reachable left p0_socket) (Reachable right p0_peg)"],
        "(DoneBiOp insert)",
    )
    task, result = solve_text(text, model, time_limit=5)
    assert result.solved, result.reason
    names = [a.name for a in result.plan]
    assert len(names) == 7 and names[-1] == "insert"
    assert Counter(names) == Counter(["transit"] * 2 + ["pick"] * 2 + ["transfer"] * 2 + ["insert"])
    assert validate_plan(task, result.plan) == (True, "ok")
    # the plan, written out, passes the pddl package's own plan check
    domain, prob = DomainParser()(render_domain(model)), ProblemParser()(text)
    PlanParser()("\n".join(str(a) for a in result.plan)).check(domain, prob)


def test_unreachable_socket_is_handed_over_through_the_table(model):
    # the socket lies on the right; only the right arm reaches it, the left reaches the middle
    objects = {
        **ID_OBJECTS,
        **typed(
            conf="qgs_right qput_right",
            pose="p1_socket",
            grasp="gr_socket",
            traj="tr4 tr5 tr6 tr7",
            region="middle",
        ),
    }
    init = [
        *ID_INIT,
        "(Reachable right p0_socket) (Reachable right p1_socket) (Reachable left p1_socket)",
        "(Reachable right p0_peg) (Supported socket p1_socket middle)",
        "(Grasp right socket gr_socket) (Kin right socket p0_socket gr_socket qgs_right tr4)",
        "(Kin right socket p1_socket gr_socket qput_right tr5)",
        "(Kin left socket p1_socket g_socket qg_left tl2)",
        "(FreeMotion right q0_right tr6 qgs_right) (FreeMotion right qput_right tr7 qg_right)",
        "(HoldingMotion right socket gr_socket qgs_right tr6 qput_right)",
    ]
    task, result = solve_text(
        problem("unreachable", objects, init, "(DoneBiOp insert)"), model, time_limit=5
    )
    assert result.solved, result.reason
    steps = [str(a) for a in result.plan]
    assert len(steps) == 11, steps
    place = next(i for i, s in enumerate(steps) if s.startswith("(place right socket"))
    pick_left = next(i for i, s in enumerate(steps) if s.startswith("(pick left socket"))
    assert place < pick_left
    assert validate_plan(task, result.plan)[0]


UNSAFE_OBJECTS = {
    **ID_OBJECTS,
    **typed(
        obj="pole",
        conf="qpole_right qaway_right",
        pose="p0_pole p1_pole",
        grasp="g_pole",
        traj="tr4 tr5 tr6 tr7 tr8",
        region="side",
    ),
}
UNSAFE_INIT = [
    *ID_INIT,
    "(Reachable left p0_socket) (Reachable right p0_peg)",
    "(AtPose pole p0_pole) (On pole table) (Graspable right pole)",
    "(Grasp right pole g_pole) (Kin right pole p0_pole g_pole qpole_right tr4)",
    "(Reachable right p0_pole) (Reachable right p1_pole)",
    "(Supported pole p1_pole side) (Kin right pole p1_pole g_pole qaway_right tr5)",
    "(FreeMotion right q0_right tr6 qpole_right)",
    "(FreeMotion right qaway_right tr7 qg_right)",
    "(HoldingMotion right pole g_pole qpole_right tr8 qaway_right)",
]


def test_unsafe_pole_is_moved_away_first(model):
    # the validator clears the insertion only with the pole at p1 (away from the meeting point)
    init = [*UNSAFE_INIT, "(BiOpClear insert qpre_left qpre_right pole p1_pole)"]
    task, result = solve_text(
        problem("unsafe", UNSAFE_OBJECTS, init, "(DoneBiOp insert)"), model, time_limit=5
    )
    assert result.solved, result.reason
    steps = [str(a) for a in result.plan]
    assert len(steps) == 11, steps
    assert any(s.startswith("(place right pole p1_pole side") for s in steps)
    assert validate_plan(task, result.plan)[0]
    # with the pole out of the way from the start, the plan is the demonstrated one
    clear = [f for f in init if "AtPose pole" not in f] + ["(AtPose pole p1_pole)"]
    clear = [f.replace("(On pole table)", "(On pole side)") for f in clear]
    _, direct = solve_text(problem("safe", UNSAFE_OBJECTS, clear, "(DoneBiOp insert)"), model)
    assert len(direct.plan) == 7


def test_unsolvable_problems_end_with_no_plan(model):
    # the pole cannot be made safe anywhere: relaxed-reachable, so the search must exhaust
    text = problem("stuck", UNSAFE_OBJECTS, UNSAFE_INIT, "(DoneBiOp insert)")
    _, result = solve_text(text, model, time_limit=3)
    assert not result.solved and result.status == "unsolvable"
    assert result.reason == "no plan: search space exhausted"
    # nobody can reach the socket: the goal is unreachable even in the relaxation
    unreachable = problem(
        "far", ID_OBJECTS, [*ID_INIT, "(Reachable right p0_peg)"], "(DoneBiOp insert)"
    )
    _, result = solve_text(unreachable, model, time_limit=3)
    assert result.status == "unsolvable" and result.reason.startswith("no plan")
    # a time limit too short for the problem
    _, result = solve_text(text, model, time_limit=1e-4)
    assert result.status == "timeout" and result.reason.startswith("no plan: time limit")


def test_search_timings(model, capsys):
    domain = DomainParser()(render_domain(model))
    cases = {
        "id": problem(
            "t",
            ID_OBJECTS,
            [*ID_INIT, "(Reachable left p0_socket)", "(Reachable right p0_peg)"],
            "(DoneBiOp insert)",
        ),
        "unsafe": problem(
            "t",
            UNSAFE_OBJECTS,
            [*UNSAFE_INIT, "(BiOpClear insert qpre_left qpre_right pole p1_pole)"],
            "(DoneBiOp insert)",
        ),
        "unsolvable": problem("t", UNSAFE_OBJECTS, UNSAFE_INIT, "(DoneBiOp insert)"),
    }
    for name, text in cases.items():
        task = from_pddl(domain, ProblemParser()(text))
        solve(task)
        t0 = time.perf_counter()
        for _ in range(20):
            r = solve(task)
        ms = (time.perf_counter() - t0) / 20 * 1e3
        with capsys.disabled():
            print(
                f"\n  search {name}: {r.status}, {len(r.plan or [])} steps, "
                f"{r.n_ground_actions} ground actions, {r.expanded} expanded, {ms:.2f} ms"
            )
        assert r.status == ("unsolvable" if name == "unsolvable" else "solved")


# -- problems from a scene graph ------------------------------------------------------------------
def test_problem_from_the_initial_scene_graph(demo, model):
    seq, _ = demo
    first = seq.frames[0]
    prob = problem_from_graph(first, model, "(DoneBiOp insert)", name="from-graph")
    text = render_problem(prob)
    parsed = ProblemParser()(text)
    parsed.check(DomainParser()(render_domain(model)))
    assert {
        "(AtPose peg p_peg_0)",
        "(On peg table)",
        "(AtConf left q_left_0)",
        "(HandEmpty right)",
        "(BiArms insert left right)",
        "(Graspable left peg)",
        "(Supported socket p_socket_0 table)",
        "(CanMove left)",
    } <= {f"({' '.join(a)})" for a in prob.init}
    kind, pose = prob.values["p_peg_0"]
    assert kind == "pose" and np.allclose(pose[:3], first.node("peg").position)
    assert prob.values["q_left_0"][1].shape == (6,)
    # what the streams would certify, optimistically, turns it into the 7-step plan
    certified = [
        ("Grasp", "left", "socket", "gs"),
        ("Grasp", "right", "peg", "gp"),
        ("Kin", "left", "socket", "p_socket_0", "gs", "qa_l", "ta"),
        ("Kin", "right", "peg", "p_peg_0", "gp", "qa_r", "tb"),
        ("Reachable", "left", "p_socket_0"),
        ("Reachable", "right", "p_peg_0"),
        ("FreeMotion", "left", "q_left_0", "tc", "qa_l"),
        ("FreeMotion", "right", "q_right_0", "td", "qa_r"),
        ("HoldingMotion", "left", "socket", "gs", "qa_l", "te", "qs_l"),
        ("HoldingMotion", "right", "peg", "gp", "qa_r", "tf", "qs_r"),
        ("BiConf", "insert", "qs_l", "qs_r", "qe_l", "qe_r"),
        ("BiStart", "insert", "qs_l", "qs_r"),
        ("BiHoldGrasp", "insert", "left", "socket", "gs"),
        ("BiHoldGrasp", "insert", "right", "peg", "gp"),
    ]
    extra = typed(grasp="gs gp", conf="qa_l qa_r qs_l qs_r qe_l qe_r", traj="ta tb tc td te tf")
    prob2 = problem_from_graph(
        first, model, "(DoneBiOp insert)", extra_init=certified, extra_objects=extra
    )
    result = solve(prob2.task(model), time_limit=5)
    assert result.solved and len(result.plan) == 7
    ProblemParser()(render_problem(prob2))


def test_goal_formulas(model):
    objects = {"pad1": "region"}
    goal = parse_goal(
        "(and (DoneBiOp insert) (On peg pad1) (not (Contact peg socket)))", model, objects
    )
    assert [str(g) for g in goal] == [
        "(DoneBiOp insert)",
        "(On peg pad1)",
        "(not (Contact peg socket))",
    ]
    for text, message in [
        ("(Holding peg)", "unknown predicate 'Holding'"),
        ("(On peg pad9)", "unknown object 'pad9'"),
        ("(On pad1 peg)", "is a region"),
        ("(On peg)", "takes 2 arguments"),
        ("(and (DoneBiOp insert)", "unbalanced"),
        ("(On ?x pad1)", "variables"),
        ("((DoneBiOp insert))", "nested expression"),
        ("(" * 3000 + "DoneBiOp insert" + ")" * 3000, "nested deeper than 64"),  # no recursion
    ]:
        with pytest.raises(ValueError, match=message):
            parse_goal(text, model, objects)


def test_the_shipped_insertion_folder_joins_its_parts_as_svip_segment_writes(model) -> None:
    """config/skills/insert's insertion effect, place-joined, Joined and their stream are what
    build_domain makes of the segmented demonstrations (the folder is segment's output)."""
    from svip.planning.tamp import load_domain
    from svip.skills.registry import find_skills

    shipped = load_domain(find_skills().get("insert"))
    for name in ("insert", "place-joined"):
        assert schema_set([shipped.action(name)]) == schema_set([model.action(name)]), name
    joined = {a for a in model.axioms if a.head[0] == "Joined"}
    assert len(joined) == 2 and joined == {a for a in shipped.axioms if a.head[0] == "Joined"}
    stream = {s.name: s for s in model.streams}["plan-joined-placement"]
    assert stream == {s.name: s for s in shipped.streams}["plan-joined-placement"]
