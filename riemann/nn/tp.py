"""The reference backbone: an SE(3)-Transformer-style graph attention network on e3nn.

Each layer: the query comes from the centre point's features; keys and values from one
channel-wise (``uvu``) tensor product of the neighbour's features with the spherical
harmonics of the relative position, weighted per edge by a radial MLP of the distance;
per-head invariant logits, softmax over each point's neighbours; then a self-interaction,
an equivariant norm and a gated non-linearity, with a residual connection.
"""

from __future__ import annotations

import torch
from e3nn import o3
from torch import nn

from riemann.nn.backbone import (
    BackboneConfig,
    LayerStack,
    hidden_irreps,
    register_backbone,
)
from riemann.nn.graph import Graph
from riemann.nn.layers import (
    EquivariantRMSNorm,
    aggregate_heads,
    gated_activation,
    neighbour_softmax,
    per_head_dot,
    radial_mlp,
)


def channelwise_tensor_product(
    irreps_node: o3.Irreps, irreps_sh: o3.Irreps, max_degree: int
) -> o3.TensorProduct:
    """``uvu`` product node x sh -> every allowed degree <= max_degree, weights per edge."""
    out, instructions = [], []
    for i1, (mul, ir1) in enumerate(irreps_node):
        for i2, (_, ir2) in enumerate(irreps_sh):
            for ir3 in ir1 * ir2:
                if ir3.l <= max_degree:
                    instructions.append((i1, i2, len(out), "uvu", True))
                    out.append((mul, ir3))
    return o3.TensorProduct(
        irreps_node,
        irreps_sh,
        o3.Irreps(out),
        instructions,
        shared_weights=False,
        internal_weights=False,
    )


class AttentionLayer(nn.Module):
    """One equivariant graph-attention layer: ``irreps_node -> hidden`` per point."""

    def __init__(self, irreps_node: o3.Irreps, config: BackboneConfig):
        super().__init__()
        c, lmax = config.channels, config.max_degree
        self.heads = config.heads
        self.hidden = hidden_irreps(c, lmax)
        self.gate = gated_activation(self.hidden)
        self.irreps_pre_gate = self.gate.irreps_in
        self.irreps_sh = o3.Irreps.spherical_harmonics(lmax, p=1)

        self.tp = channelwise_tensor_product(irreps_node, self.irreps_sh, lmax)
        self.radial = radial_mlp(config.radial_basis, config.radial_hidden, self.tp.weight_numel)
        self.key = o3.Linear(self.tp.irreps_out, self.hidden)
        self.value = o3.Linear(self.tp.irreps_out, self.irreps_pre_gate)
        self.query = o3.Linear(irreps_node, self.hidden)
        self.self_interaction = o3.Linear(irreps_node, self.irreps_pre_gate)
        self.norm = EquivariantRMSNorm(self.irreps_pre_gate)
        self.residual = o3.Irreps(irreps_node) == self.hidden

    def forward(
        self,
        h: torch.Tensor,
        graph: Graph,
        sh: torch.Tensor,
        emb: torch.Tensor,
        envelope: torch.Tensor,
    ) -> torch.Tensor:
        edge = self.tp(h[graph.src], sh, self.radial(emb))
        logits = per_head_dot(self.hidden, self.heads, self.query(h)[graph.dst], self.key(edge))
        alpha = neighbour_softmax(logits, envelope, graph.dst, graph.num_nodes)
        msg = aggregate_heads(
            self.irreps_pre_gate, self.heads, alpha, self.value(edge), graph.dst, graph.num_nodes
        )
        out = self.gate(self.norm(msg + self.self_interaction(h)))
        return out + h if self.residual else out


@register_backbone("tp")
class TensorProductBackbone(LayerStack):
    """Stack of :class:`AttentionLayer` with a linear read-out to ``irreps_out``."""

    layer_type = AttentionLayer

    def forward_graph(self, features: torch.Tensor, graph: Graph) -> torch.Tensor:
        lmax = self.config.max_degree
        sh = o3.spherical_harmonics(
            list(range(lmax + 1)), graph.vec, normalize=True, normalization="component"
        )
        emb, envelope = self.radial_embedding(graph.length)
        h = self.embed(features)
        for layer in self.layers:
            h = layer(h, graph, sh, emb, envelope)
        return self.readout(h)
