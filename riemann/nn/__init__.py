"""Equivariant backbones behind one interface; ``build_backbone(name, ...)`` picks one."""

import riemann.nn.so2  # noqa: F401  (registers the "so2" backbone)
from riemann.nn import tp  # noqa: F401  (registers the "tp" backbone)
from riemann.nn.backbone import (
    BACKBONES,
    BackboneConfig,
    EquivariantBackbone,
    build_backbone,
    hidden_irreps,
    vector_irreps,
)
from riemann.nn.graph import Graph, radius_graph

__all__ = [
    "BACKBONES",
    "BackboneConfig",
    "EquivariantBackbone",
    "Graph",
    "build_backbone",
    "hidden_irreps",
    "radius_graph",
    "vector_irreps",
]
