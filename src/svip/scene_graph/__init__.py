"""Scene graphs from perception, event-driven sequences and their segmentation into skills."""

from svip.scene_graph.builder import SceneGraphBuilder
from svip.scene_graph.dataset import SkillDataset
from svip.scene_graph.decision_variables import (
    BimanualVariables,
    PickVariables,
    decision_variables,
)
from svip.scene_graph.graph import (
    AT_CONF,
    AT_GRASP,
    AT_POSE,
    AT_RELATIVE_POSE,
    CONTACT,
    Edge,
    GraphNode,
    SceneGraph,
)
from svip.scene_graph.hysteresis import Latch
from svip.scene_graph.observation import Observation
from svip.scene_graph.sequence import (
    BimanualSegment,
    GraphEvent,
    GraphSequence,
    Operation,
    Segmentation,
    SegmentationError,
    build_sequence,
    segment,
)
from svip.scene_graph.settings import (
    Region,
    SceneGraphConfig,
    fixture_regions,
    load_scene_graph_config,
    regions_from_cell,
)

__all__ = [
    "AT_CONF",
    "AT_GRASP",
    "AT_POSE",
    "AT_RELATIVE_POSE",
    "CONTACT",
    "BimanualSegment",
    "BimanualVariables",
    "Edge",
    "GraphEvent",
    "GraphNode",
    "GraphSequence",
    "Latch",
    "Observation",
    "Operation",
    "PickVariables",
    "Region",
    "SceneGraph",
    "SceneGraphBuilder",
    "SceneGraphConfig",
    "Segmentation",
    "SegmentationError",
    "SkillDataset",
    "build_sequence",
    "decision_variables",
    "fixture_regions",
    "load_scene_graph_config",
    "regions_from_cell",
    "segment",
]
