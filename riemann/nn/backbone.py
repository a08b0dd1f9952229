"""The interface every equivariant backbone implements, and the registry that picks one.

A backbone maps per-point scalar features on a point cloud to per-point fields of the
requested irreps. Only relative positions enter (through the radius graph), so the
output is invariant to translations and, for a rotation ``R`` of the input positions,
each output irrep of degree ``l`` turns by its Wigner-D matrix ``D_l(R)`` (for degree 1,
``D_1(R) = R``: vectors in world x, y, z). Every irrep has even parity: the network is
SO(3)-equivariant, not O(3), so that it can tell a right-handed frame from its mirror
image (a mug is mirror-symmetric; its grasp frame is not).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from e3nn import o3
from torch import nn

from riemann.nn.graph import Graph, radius_graph
from riemann.nn.layers import RadialEmbedding


@dataclass(frozen=True)
class BackboneConfig:
    """Size and reach of one equivariant network (one row of the paper's Table 4)."""

    layers: int = 2
    max_degree: int = 2
    channels: int = 8
    heads: int = 1
    radius: float = 0.05
    max_neighbors: int = 16
    radial_basis: int = 8
    radial_hidden: int = 32

    def __post_init__(self) -> None:
        for name in ("layers", "channels", "heads", "max_neighbors", "radial_basis"):
            if getattr(self, name) < 1:
                raise ValueError(f"backbone {name} must be >= 1, got {getattr(self, name)}")
        if self.max_degree < 0:
            raise ValueError(f"backbone max_degree must be >= 0, got {self.max_degree}")
        if self.radius <= 0:
            raise ValueError(f"backbone radius must be positive, got {self.radius}")
        if self.channels % self.heads:
            raise ValueError(
                f"backbone channels ({self.channels}) must be divisible by heads ({self.heads})"
            )

    def to_dict(self) -> dict:
        return asdict(self)


def hidden_irreps(channels: int, max_degree: int) -> o3.Irreps:
    """``channels`` copies of every degree 0..max_degree, all of even parity."""
    return o3.Irreps([(channels, (l, 1)) for l in range(max_degree + 1)])


def vector_irreps(count: int) -> o3.Irreps:
    """``count`` type-1 (vector) outputs, in the parity convention of the backbones."""
    return o3.Irreps([(count, (1, 1))])


class EquivariantBackbone(nn.Module):
    """Base class: builds the radius graph, then runs the network on it.

    Subclasses implement :meth:`forward_graph`. Inputs: ``pos`` (N, 3), ``features``
    (N, irreps_in.dim) scalars, ``batch`` (N,) cloud index of each point. Output:
    (N, irreps_out.dim).
    """

    def __init__(self, irreps_in: o3.Irreps, irreps_out: o3.Irreps, config: BackboneConfig):
        super().__init__()
        self.irreps_in = o3.Irreps(irreps_in)
        self.irreps_out = o3.Irreps(irreps_out)
        if self.irreps_in.lmax > 0:
            raise ValueError(f"backbone inputs must be scalars, got irreps {self.irreps_in}")
        self.config = config

    def build_graph(self, pos: torch.Tensor, batch: torch.Tensor | None) -> Graph:
        return radius_graph(pos, self.config.radius, self.config.max_neighbors, batch)

    def forward(
        self, pos: torch.Tensor, features: torch.Tensor, batch: torch.Tensor | None = None
    ) -> torch.Tensor:
        if features.shape != (pos.shape[0], self.irreps_in.dim):
            raise ValueError(
                f"features must have shape ({pos.shape[0]}, {self.irreps_in.dim}), "
                f"got {tuple(features.shape)}"
            )
        return self.forward_graph(features, self.build_graph(pos, batch))

    def forward_graph(self, features: torch.Tensor, graph: Graph) -> torch.Tensor:
        raise NotImplementedError


class LayerStack(EquivariantBackbone):
    """Scalar embedding, ``config.layers`` layers of ``layer_type``, linear read-out.

    ``layer_type(irreps_node, config)`` maps ``irreps_node`` to the hidden irreps; the
    first layer sees the embedded scalars, every later one the hidden irreps.
    """

    layer_type: type[nn.Module]

    def __init__(self, irreps_in: o3.Irreps, irreps_out: o3.Irreps, config: BackboneConfig):
        super().__init__(irreps_in, irreps_out, config)
        hidden = hidden_irreps(config.channels, config.max_degree)
        self.embed = o3.Linear(self.irreps_in, o3.Irreps([(config.channels, (0, 1))]))
        self.radial_embedding = RadialEmbedding(config.radius, config.radial_basis)
        irreps, layers = self.embed.irreps_out, []
        for _ in range(config.layers):
            layers.append(self.layer_type(irreps, config))
            irreps = hidden
        self.layers = nn.ModuleList(layers)
        self.readout = o3.Linear(hidden, self.irreps_out)


BACKBONES: dict[str, type[EquivariantBackbone]] = {}


def register_backbone(name: str):
    """Class decorator: make a backbone selectable by ``backbone: <name>`` in the YAML."""

    def add(cls: type[EquivariantBackbone]) -> type[EquivariantBackbone]:
        BACKBONES[name] = cls
        return cls

    return add


def build_backbone(
    name: str, irreps_in: o3.Irreps | str, irreps_out: o3.Irreps | str, config: BackboneConfig
) -> EquivariantBackbone:
    """Instantiate the backbone registered under ``name``."""
    if name not in BACKBONES:
        raise ValueError(f"unknown backbone '{name}'; expected one of {sorted(BACKBONES)}")
    return BACKBONES[name](o3.Irreps(irreps_in), o3.Irreps(irreps_out), config)
