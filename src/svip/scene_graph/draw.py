"""A picture of an event-driven scene graph sequence, as in the paper's Fig. 2: one panel per
graph, grippers on top, objects in the middle, regions at the bottom, labelled edges."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from svip.scene_graph.graph import AT_CONF, AT_GRASP, SceneGraph
from svip.scene_graph.sequence import GraphSequence

ROW = {"gripper": 2.0, "object": 1.0, "region": 0.0}
COLOUR = {"gripper": "#4a86e8", "object": "#d88782", "region": "#b7b7b7"}


def _layout(graph: SceneGraph) -> dict[str, tuple[float, float]]:
    pos = {}
    for kind, y in ROW.items():
        nodes = graph.nodes_of(kind)
        # order by x in the world where known, so left stays left
        nodes = sorted(
            nodes, key=lambda n: (n.position[0] if n.position is not None else 0.0, n.name)
        )
        xs = np.linspace(0.0, 1.0, len(nodes) + 2)[1:-1]
        pos.update({n.name: (float(x), y) for n, x in zip(nodes, xs, strict=True)})
    return pos


def _edge_label(edge) -> str:
    if edge.predicate == AT_CONF:
        return "AtConf q"
    if edge.predicate == AT_GRASP:
        return "AtGrasp g"
    if edge.pose is not None and edge.predicate != "Contact":
        return f"{edge.predicate} p"
    return edge.predicate


def _bend(predicate: str, x_child: float) -> float:
    """AtConf arcs swing outwards around the object row; Contact arcs bow upwards."""
    if predicate == AT_CONF:
        return -0.45 if x_child < 0.5 else 0.45
    return 0.3 if predicate == "Contact" else 0.0


def draw_graph(ax, graph: SceneGraph, title: str) -> None:
    pos = _layout(graph)
    for edge in graph.edges:
        (x0, y0), (x1, y1) = pos[edge.parent], pos[edge.child]
        bend = _bend(edge.predicate, x1)
        ax.annotate(
            "",
            xy=(x1, y1),
            xytext=(x0, y0),
            arrowprops={
                "arrowstyle": "->",
                "color": "#555555",
                "connectionstyle": f"arc3,rad={bend}",
                "shrinkA": 12,
                "shrinkB": 12,
            },
        )
        # the label sits on the arc's middle: the chord's midpoint moved along its normal
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        dx, dy = x1 - x0, y1 - y0
        lx, ly = mx + bend * dy / 2 * 0.5, my - bend * dx / 2 * 3.0
        ax.text(
            lx,
            ly,
            _edge_label(edge),
            fontsize=6,
            ha="center",
            va="center",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
        )
    for node in graph.nodes:
        x, y = pos[node.name]
        ax.scatter([x], [y], s=500, c=COLOUR[node.kind], zorder=3, edgecolors="black")
        ax.text(x, y, node.name, fontsize=6, ha="center", va="center", zorder=4)
    ax.set_title(title, fontsize=8)
    ax.set_xlim(-0.05, 1.05)
    ax.set_ylim(-0.5, 2.5)
    ax.axis("off")


def draw_sequence(sequence: GraphSequence, path: str | Path, columns: int = 4) -> Path:
    """Draw G(D) (one panel per event graph) into a PNG at `path`."""
    events = sequence.events
    if not events:
        raise ValueError("draw_sequence: the sequence has no graphs")
    cols = min(columns, len(events))
    rows = int(np.ceil(len(events) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for k, (ax, e) in enumerate(zip(axes.ravel(), events, strict=False)):
        draw_graph(ax, e.graph, f"G{k}  frame {e.index}  t = {e.time:.2f} s")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
