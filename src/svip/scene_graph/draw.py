"""A picture of an event-driven scene graph sequence, as in the paper's Fig. 2: one panel per
graph, grippers on top, objects in the middle, regions at the bottom, every edge labelled with
its predicate and the continuous variable it carries (q, g, p). With a segmentation, each panel
also says which operations start during it and which graphs are G_pre / G_mid / G_eff of a
bimanual skill; each panel lists the edges that changed since the previous graph."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, FancyArrowPatch
from matplotlib.path import Path as MplPath

from svip.files import write_atomic
from svip.scene_graph.graph import (
    AT_CONF,
    AT_GRASP,
    AT_POSE,
    AT_RELATIVE_POSE,
    CONTACT,
    Edge,
    SceneGraph,
)
from svip.scene_graph.sequence import GraphSequence, Segmentation

ROW = {"gripper": 2.6, "object": 1.3, "region": 0.0}
COLOUR = {"gripper": "#6fa8dc", "object": "#e6a09a", "region": "#cccccc"}
EDGE_COLOUR = {
    AT_CONF: "#7f7f7f",
    AT_GRASP: "#1f4e9a",
    AT_POSE: "#6b4f2a",
    AT_RELATIVE_POSE: "#6b4f2a",
    CONTACT: "#c0392b",
}
RADIUS = 0.3
WIDTH = 3.0  # x span of the node rows
LEGEND = (
    "AtConf(h) q: arm joints of gripper h",
    "AtGrasp(h, o) g: pose of h in o's frame",
    "AtPose(o) p: pose of o on the table",
    "AtRelativePose(r, o) p: pose of o in region r",
    "Contact(o1, o2): the objects touch",
)


def _layout(graph: SceneGraph) -> dict[str, np.ndarray]:
    """Node centres: one row per kind, ordered by world x (the left arm stays on the left)."""
    pos = {}
    for kind, y in ROW.items():
        nodes = sorted(
            graph.nodes_of(kind),
            key=lambda n: (n.position[0] if n.position is not None else 0.0, n.name),
        )
        xs = np.linspace(0.0, WIDTH, len(nodes) + 2)[1:-1]
        if kind != "region" and len(nodes) > 1:
            xs = np.linspace(0.5, WIDTH - 0.5, len(nodes))  # objects under their grippers
        pos.update({n.name: np.array([float(x), y]) for n, x in zip(nodes, xs, strict=True)})
    return pos


def edge_label(edge: Edge) -> str:
    """The predicate with the symbol of its continuous value, as Pr(G) names it."""
    if edge.predicate == AT_CONF:
        return f"AtConf\nq_{edge.child}"
    if edge.predicate == AT_GRASP:
        return f"AtGrasp\ng_{edge.parent}_{edge.child}"
    if edge.predicate in (AT_POSE, AT_RELATIVE_POSE):
        return f"{edge.predicate}\np_{edge.child}"
    return edge.predicate


def _control_point(edge: Edge, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where the edge's curve bends: AtConf swings outside the object row, Contact bows up."""
    mid = (a + b) / 2
    if edge.predicate == AT_CONF:
        outside = -2.0 if b[0] < WIDTH / 2 else WIDTH + 2.0
        return np.array([outside, ROW["object"]])
    if edge.predicate == CONTACT or abs(a[1] - b[1]) < 1e-9:
        return mid + np.array([0.0, 0.55])
    return mid


def _bezier(a: np.ndarray, c: np.ndarray, b: np.ndarray, n: int = 60) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1 - s) ** 2 * a + 2 * (1 - s) * s * c + s**2 * b


def _trimmed(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The curve without the parts inside the two end nodes."""
    keep = (np.linalg.norm(points - a, axis=1) > RADIUS + 0.02) & (
        np.linalg.norm(points - b, axis=1) > RADIUS + 0.06
    )
    return points[keep] if keep.sum() >= 2 else points[[0, -1]]


def draw_graph(ax, graph: SceneGraph, title: str, note: str = "") -> None:
    pos = _layout(graph)
    for edge in graph.edges:
        a, b = pos[edge.parent], pos[edge.child]
        curve = _trimmed(_bezier(a, _control_point(edge, a, b), b), a, b)
        colour = EDGE_COLOUR.get(edge.predicate, "#555555")
        ax.add_patch(
            FancyArrowPatch(
                path=MplPath(curve),
                arrowstyle="-|>,head_length=4,head_width=2.5",
                color=colour,
                lw=1.3,
                zorder=2,
            )
        )
        # on the curve's middle; nearer the child for edges from a region to an object
        share = 0.55 if edge.predicate in (AT_POSE, AT_RELATIVE_POSE) else 0.5
        label_at = curve[int(share * (len(curve) - 1))]
        ax.text(
            *label_at,
            edge_label(edge),
            fontsize=6.5,
            linespacing=1.1,
            color=colour,
            ha="center",
            va="center",
            zorder=5,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": colour, "lw": 0.5},
        )
    for node in graph.nodes:
        centre = pos[node.name]
        ax.add_patch(Circle(centre, RADIUS, fc=COLOUR[node.kind], ec="black", lw=0.8, zorder=3))
        ax.text(*centre, node.name, fontsize=7.5, ha="center", va="center", zorder=4)
    ax.set_title(title, fontsize=9, fontweight="bold")
    if note:
        ax.text(WIDTH / 2, -0.55, note, fontsize=6.5, ha="center", va="top", linespacing=1.35)
    ax.set_xlim(-1.2, WIDTH + 1.2)
    ax.set_ylim(-2.75, 3.0)
    ax.set_aspect("equal")
    ax.axis("off")


def _changes(previous: SceneGraph | None, graph: SceneGraph) -> str:
    """'+ AtGrasp(left, socket)  - AtPose(table, socket)' (AtConf edges left out)."""
    if previous is None:
        return "first graph"
    before, after = previous.structure(), graph.structure()
    label = {e.key: e.label for e in (*previous.edges, *graph.edges)}
    added = sorted(label[k] for k in after - before if k[2] != AT_CONF)
    removed = sorted(label[k] for k in before - after if k[2] != AT_CONF)
    parts = [f"+ {x}" for x in added] + [f"- {x}" for x in removed]
    return "\n".join(parts) if parts else "no change of edges"


def _roles(sequence: GraphSequence, segmentation: Segmentation | None) -> list[list[str]]:
    """Per event graph: 'G_pre of insert', ... and the operations that start during it."""
    events = sequence.events
    bounds = [e.index for e in events] + [len(sequence.frames)]
    roles: list[list[str]] = [[] for _ in events]
    if segmentation is None:
        return roles

    def event_at(frame: int) -> int:
        return max(i for i, start in enumerate(bounds[:-1]) if start <= frame)

    for seg in segmentation.bimanual:
        for name, span in (("pre", seg.t_pre), ("mid", seg.t_mid), ("eff", seg.t_eff)):
            if span[1] > span[0]:
                t = float(sequence.times[span[0]])
                roles[event_at(span[0])].append(f"{seg.skill}: T_{name} from t = {t:.2f} s")
    for op in sorted(segmentation.operations, key=lambda o: o.start):
        roles[event_at(op.start)].append(f"then {op.label}")
    return roles


def draw_sequence(
    sequence: GraphSequence,
    path: str | Path,
    columns: int = 4,
    segmentation: Segmentation | None = None,
    title: str | None = None,
) -> Path:
    """Draw G(D) (one panel per event graph) into a PNG at `path`, written atomically."""
    events = sequence.events
    if not events:
        raise ValueError("draw_sequence: the sequence has no graphs")
    cols = min(columns, len(events))
    rows = int(np.ceil(len(events) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 5.0 * rows + 0.6), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    roles = _roles(sequence, segmentation)
    previous = None
    for k, (ax, e) in enumerate(zip(axes.ravel(), events, strict=False)):
        note = "\n".join([_changes(previous, e.graph), *roles[k]])
        draw_graph(ax, e.graph, f"G{k}   t = {e.time:.2f} s  (frame {e.index})", note)
        previous = e.graph
    if title:
        fig.suptitle(textwrap.fill(title, width=48 * cols), fontsize=10)
    legend = textwrap.fill("    ".join(LEGEND), width=75 * cols)
    fig.text(0.5, 0.01, legend, fontsize=6.5, ha="center", va="bottom", color="#333333")
    fig.tight_layout(rect=(0, 0.03, 1, 0.97 if title else 1))
    try:
        path = write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=130))
    finally:
        plt.close(fig)
    return path
