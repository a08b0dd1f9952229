"""Reductions over the points of each cloud in a flattened batch (``segment``: cloud index
per point), the softmax-weighted means every step of the policy is made of."""

from __future__ import annotations

import torch


def segment_sum(values: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Sum of rows of ``values`` (M, ...) per segment -> (count, ...)."""
    out = torch.zeros((count, *values.shape[1:]), dtype=values.dtype, device=values.device)
    return out.index_add_(0, segment, values)


def segment_max(x: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Largest value of ``x`` (M,) within each segment -> (count,)."""
    peak = torch.full((count,), -torch.inf, dtype=x.dtype, device=x.device)
    return peak.scatter_reduce(0, segment, x, reduce="amax", include_self=True)


def segment_logsumexp(x: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """log sum exp of ``x`` (M,) within each segment -> (count,)."""
    peak = segment_max(x.detach(), segment, count)
    return peak + segment_sum((x - peak[segment]).exp(), segment, count).log()


def segment_log_softmax(x: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Log-softmax of ``x`` (M,) within each segment."""
    return x - segment_logsumexp(x, segment, count)[segment]


def segment_softmax(logits: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Softmax of ``logits`` (M,) within each segment."""
    return segment_log_softmax(logits, segment, count).exp()


def segment_argmax(x: torch.Tensor, segment: torch.Tensor, count: int) -> torch.Tensor:
    """Index into ``x`` (M,) of each segment's largest value (the first of ties) -> (count,)."""
    peak = segment_max(x.detach(), segment, count)
    index = torch.arange(x.shape[0], device=x.device)
    index = torch.where(x.detach() == peak[segment], index, x.shape[0])
    first = torch.full((count,), x.shape[0], dtype=index.dtype, device=x.device)
    return first.scatter_reduce(0, segment, index, reduce="amin", include_self=True)


def weighted_mean(
    weights: torch.Tensor, values: torch.Tensor, segment: torch.Tensor, count: int
) -> torch.Tensor:
    """Per segment, the sum of ``weights`` (M,) times ``values`` (M, ...) -> (count, ...)."""
    shape = (-1,) + (1,) * (values.dim() - 1)
    return segment_sum(weights.reshape(shape) * values, segment, count)
