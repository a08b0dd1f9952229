"""The fast backbone: eSCN / EquiformerV2-style SO(2)-reduced graph attention, ``so2``.

One module per concern:

* :mod:`.convolution`: the maths, the SO(2) convolution of a message in its edge's frame;
* :mod:`.layer`: the attention layer and the backbone (registered as ``"so2"``);
* :mod:`.scheduling`: which edges are processed together, in which layout
  (runs of nodes for the PyTorch path, blocks of edges for the kernel);
* :mod:`.kernel`: the fused C++ inference kernel and its binding;
* :mod:`.execution`: how the layers run (:class:`Execution`), set with
  :func:`set_execution`.
"""

from riemann.nn.so2.convolution import ConvMaps, SO2Convolution, coefficient_index
from riemann.nn.so2.execution import Execution
from riemann.nn.so2.layer import SO2AttentionLayer, SO2Backbone, edge_attention, set_execution
from riemann.nn.so2.scheduling import (
    EdgeBlocks,
    Neighbourhood,
    build_edge_blocks,
    build_neighbourhood,
)

__all__ = [
    "ConvMaps",
    "EdgeBlocks",
    "Execution",
    "Neighbourhood",
    "SO2AttentionLayer",
    "SO2Backbone",
    "SO2Convolution",
    "build_edge_blocks",
    "build_neighbourhood",
    "coefficient_index",
    "edge_attention",
    "set_execution",
]
