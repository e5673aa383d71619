"""What the perception node publishes of a perceived frame (svip_perception.perception_node);
svip.execution.remote.perception_from_parts reads it back on the other side of the graph."""

from __future__ import annotations

import numpy as np

from svip.cell.objects import ObjectRegistry, object_registry
from svip.perception.clouds import Perception


def published_cloud(
    seen: Perception, registry: ObjectRegistry | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The labelled scene cloud as the perception node publishes it (perception/points): each
    perceived object's points are its object cloud, so that perception_from_parts gives back
    the clouds perceive() made, a partly hidden object's completed on its model's hidden top
    face too (the scene cloud has only the points the camera saw: through the graph the peg in
    the socket's mouth was cut at the mouth, its points more than Contact's 2 cm from the
    socket's, while in process they came within 1.2-1.6 cm)."""
    registry = registry if registry is not None else object_registry()
    points = np.asarray(seen.scene_cloud, dtype=np.float64).reshape(-1, 3)
    labels = np.asarray(seen.labels)
    own = [registry.label_of(name) for name in seen.object_clouds]
    keep = ~np.isin(labels, own)
    parts, tags = [points[keep]], [labels[keep]]
    for name, cloud in seen.object_clouds.items():
        cloud = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
        parts.append(cloud)
        tags.append(np.full(len(cloud), registry.label_of(name), dtype=labels.dtype))
    return np.concatenate(parts), np.concatenate(tags)
