"""The scene graph as the console shows it: the picture `svip graph` draws of one graph
(svip.scene_graph.draw: grippers, objects and regions as nodes, edges labelled with their
predicates), as an RGB image, and its edges as text."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from svip.scene_graph.draw import draw_graph
from svip.scene_graph.graph import AT_CONF, SceneGraph


def graph_picture(graph: SceneGraph, title: str, size_in: tuple[float, float] = (4.4, 4.6)):
    """(H, W, 3) uint8: one panel of `svip graph`'s figure for `graph`."""
    fig, ax = plt.subplots(figsize=size_in)
    try:
        draw_graph(ax, graph, title)
        fig.tight_layout()
        fig.canvas.draw()
        image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)
    return image


def graph_lines(graph: SceneGraph) -> list[str]:
    """One line per edge ('AtGrasp(left, socket)'), AtConf last (every gripper has one)."""
    edges = sorted(graph.edges, key=lambda e: (e.predicate == AT_CONF, e.label))
    return [e.label for e in edges]
