"""The SO(2) convolution: an edge's message as an equivariant map in the edge's own frame.

A tensor product of a neighbour's features with the spherical harmonics of the edge is,
once both are expressed in a frame whose y-axis (e3nn's polar axis) is the edge
direction, a linear map that only mixes coefficients of the same order ``m`` (Passaro and
Zitnick, ICML 2023): one shared linear map per order, a complex multiplication for
``m > 0`` (it commutes with rotations about the edge), with inputs scaled per edge by a
radial MLP of the edge length. O(L^3) work per edge instead of the O(L^6) of
Clebsch-Gordan products. Coefficients are order-major
(:func:`riemann.nn.wigner.order_major_layout`): (K, C, E), K = (L+1)^2, C channels,
edges last.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import nn
from torch.nn import functional as F

from riemann.nn.backbone import BackboneConfig
from riemann.nn.layers import radial_mlp
from riemann.nn.wigner import order_major_layout


def coefficient_index(channels: int, lmax: int) -> torch.Tensor:
    """Permutation from e3nn layout (degree blocks of (C, 2l+1)) to (K, C) layout, K in
    order-major order (:func:`order_major_layout`): (K*C,)."""
    index = [
        channels * l * l + c * (2 * l + 1) + l + m
        for l, m in order_major_layout(lmax)
        for c in range(channels)
    ]
    return torch.tensor(index)  # index[k * C + c]: e3nn position of coefficient k, channel c


class SO2Convolution(nn.Module):
    """Edge-frame linear map from (K_in, C, E) coefficients (order-major) to the message.

    Order m only feeds order m; the +-m pair transforms like ``x_{-m} + i x_{+m}`` under
    rotations about the edge, so multiplying it by ``W1 + i W2`` is the most general
    equivariant map. Inputs are first scaled by per-edge radial weights, one per
    (m, l_in, channel) and shared by +-m (EquiformerV2). Inputs are either scalars
    (``l_in = 0``: only m = 0 is fed) or every degree up to ``lmax``. Output: ``gates``
    scalars (G, E) and the order-major message (K_out, C, E), only the m = 0 rows when
    ``l_in = 0``.
    """

    def __init__(self, l_in: int, gates: int, config: BackboneConfig):
        super().__init__()
        C, lmax = config.channels, config.max_degree
        if l_in not in (0, lmax):
            raise ValueError(f"SO2Convolution supports l_in = 0 or {lmax}, got {l_in}")
        counts = [l_in + 1] + [l_in - m + 1 for m in range(1, l_in + 1)]  # degrees per order
        self.chunks = (counts[0] * C, *(2 * n * C for n in counts[1:]))  # rows per order
        self.w0 = nn.Parameter(
            torch.randn(gates + (lmax + 1) * C, counts[0] * C) / math.sqrt(counts[0] * C)
        )
        self.w_re = nn.ParameterList()
        self.w_im = nn.ParameterList()
        for m in range(1, l_in + 1):
            n_in, n_out = counts[m] * C, (lmax - m + 1) * C
            self.w_re.append(nn.Parameter(torch.randn(n_out, n_in) / math.sqrt(2 * n_in)))
            self.w_im.append(nn.Parameter(torch.randn(n_out, n_in) / math.sqrt(2 * n_in)))
        # Radial weight of each input entry (order-major row, channel): +-m share one.
        layout = order_major_layout(l_in)
        tied = {lm: r for r, lm in enumerate(lm for lm in layout if lm[1] >= 0)}
        share = [tied[l, abs(m)] * C + c for (l, m) in layout for c in range(C)]
        self.register_buffer("radial_index", torch.tensor(share), persistent=False)
        self.radial = radial_mlp(config.radial_basis, config.radial_hidden, len(tied) * C)

    def radial_weights(self) -> tuple[torch.Tensor, ...]:
        """The radial MLP's (w1, b1, w2, b2, w3, b3); w3 and b3 have one row per tied
        (m >= 0, l, channel) entry, which ``radial_index`` expands to every input entry."""
        first, _, second, _, last = self.radial
        return first.weight, first.bias, second.weight, second.bias, last.weight, last.bias

    def blocks(self) -> tuple[torch.Tensor, ...]:
        """Each order's block matrix ``[[W1, -W2], [W2, W1]]`` (m = 1 .. l_in)."""
        return tuple(
            torch.cat([torch.cat([re, -im], 1), torch.cat([im, re], 1)], 0)
            for re, im in zip(self.w_re, self.w_im, strict=True)
        )

    def maps(self) -> ConvMaps:
        """What every run of edges shares, built once per layer call: the radial MLP's
        weights with its last layer expanded to one row per input entry, W0 and the
        blocks."""
        *hidden, w3, b3 = self.radial_weights()
        radial = (*hidden, w3[self.radial_index], b3[self.radial_index])
        return ConvMaps(radial, self.w0, self.blocks())


class ConvMaps(NamedTuple):
    """The weights of one :class:`SO2Convolution`, as plain tensors (:meth:`maps`)."""

    radial: tuple[torch.Tensor, ...]  # w1, b1, w2, b2 and the tied last layer w3, b3
    w0: torch.Tensor  # order 0: (gates + (lmax + 1) C, (l_in + 1) C)
    blocks: tuple[torch.Tensor, ...]  # orders m > 0: [[W1, -W2], [W2, W1]]

    def flat(self) -> tuple[torch.Tensor, ...]:
        """All the tensors, in the order :meth:`unflat` reads them."""
        return (*self.radial, self.w0, *self.blocks)

    @classmethod
    def unflat(cls, tensors: tuple[torch.Tensor, ...]) -> ConvMaps:
        return cls(tuple(tensors[:6]), tensors[6], tuple(tensors[7:]))


def so2_convolution(
    x: torch.Tensor, emb: torch.Tensor, maps: ConvMaps, gates: int, chunks: tuple[int, ...]
) -> tuple[torch.Tensor, torch.Tensor]:
    """:class:`SO2Convolution` applied: ``x`` (K_in, C, E) in the edge frame, ``emb``
    (E, radial_basis); ``chunks`` the rows of each order -> (gates (G, E), message)."""
    C, E = x.shape[1], x.shape[2]
    w1, b1, w2, b2, w3, b3 = maps.radial
    hidden = F.silu(F.linear(F.silu(F.linear(emb, w1, b1)), w2, b2))  # (E, radial_hidden)
    scale = torch.addmm(b3[:, None], w3, hidden.T)  # (K_in * C, E)
    xs = (x.reshape(-1, E) * scale).split(chunks, 0)
    y0 = maps.w0 @ xs[0]
    # [y_-; y_+] = [[W1, -W2], [W2, W1]] [x_-; x_+], i.e. (W1 + iW2)(x_- + ix_+).
    ys = [y0[gates:]] + [w @ xm for xm, w in zip(xs[1:], maps.blocks, strict=True)]
    return y0[:gates], torch.cat(ys, 0).view(-1, C, E)
