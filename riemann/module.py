"""LightningModule around the policy: Algorithm 1's loss, per-network learning rates,
the position-only warm-up, and validation by SE(3) geodesic distance."""

from __future__ import annotations

import math
from typing import Any, Literal

import lightning as L
import torch

from riemann.config import PolicyConfig
from riemann.geometry import geodesic_distance, rotation_angle
from riemann.model import PolicyOutput, RiEMannPolicy, policy_loss


def _plain(value: Any) -> Any:
    """Tuples to lists, recursively, so the configuration reads back from YAML as written."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


class RiEMannModule(L.LightningModule):
    """Trains :class:`RiEMannPolicy`; the checkpoint carries the resolved policy config.

    ``roi_reference``: the ROI centre in training, ``"ground_truth"`` (the authors' code)
    or ``"saliency"`` (phi's prediction, as at inference); ``roi_jitter`` (metres) moves the
    ground-truth centre of psi1's ROI (psi2's stays on the target) by isotropic Gaussian
    noise of that standard deviation per axis, so that psi1 learns to find the target
    from ROIs as far off as phi's at inference instead of returning the ROI's centre.
    ``pool_reference``: the centre of psi2's r2 pooling in training, ``"prediction"``
    (psi1's translation, as at inference, so that psi2 learns correct axes wherever psi1
    points) or ``"ground_truth"``.
    ``heatmap_weight``, ``heatmap_sigma``: phi's dense heat-map term (see
    :func:`riemann.model.heatmap_divergence`), off at 0; ``translation_heatmap_weight``
    the same term for psi1 on its ROI. ``axis_field_weight``: psi2's per-point axis term
    (:func:`riemann.model.axis_field_error`), off at 0.
    With the policy's ``anchor: true``, the anchor (each training cloud's point nearest
    the target) replaces the target as phi's and psi1's label and as every ground-truth
    centre, and the policy's offset t_o is set at the start of training to the training
    demos' mean of R^T (t - a).
    Validation always uses predictions.
    """

    def __init__(
        self,
        model_config: str = "conf/model/cpu.yaml",
        model_overrides: dict[str, Any] | None = None,
        lr_saliency: float = 1e-3,
        lr_translation: float = 5e-4,
        lr_orientation: float = 5e-4,
        lr_step_epochs: int = 50,
        lr_gamma: float = 0.5,
        axis_weight: float = 0.1,
        position_warmup_epochs: int = 1,
        roi_reference: Literal["ground_truth", "saliency"] = "ground_truth",
        pool_reference: Literal["prediction", "ground_truth"] = "prediction",
        roi_jitter: float = 0.0,
        heatmap_weight: float = 0.0,
        heatmap_sigma: float = 0.01,
        translation_heatmap_weight: float = 0.0,
        axis_field_weight: float = 0.0,
    ):
        super().__init__()
        config = PolicyConfig.from_yaml(model_config, model_overrides)
        self.save_hyperparameters()
        self.policy = RiEMannPolicy(config)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        # The resolved configuration travels with the weights: load() needs no YAML file.
        checkpoint["policy_config"] = _plain(self.policy.config.to_dict())

    def on_train_start(self) -> None:
        """With ``anchor: true``, t_o from the training demos in closed form (their mean of
        R^T (t - a)) before the first step: a constant of the task, not a weight to learn."""
        if self.policy.config.anchor:
            dataset = self.trainer.train_dataloader.dataset
            items = [dataset[i] for i in range(len(dataset))]
            pose = torch.stack([it["pose"] for it in items])
            R, t = pose[:, :3, :3], pose[:, :3, 3]
            a = self.policy.reference_point([it["xyz"].to(t.dtype) for it in items], t)
            offset = (R.transpose(-1, -2) @ (t - a)[..., None])[..., 0].mean(0)
            self.policy.anchor_offset.copy_(offset)

    def reference_point(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, 3) the ground-truth centre and label of phi and psi1: the target's
        translation, or with ``anchor: true`` each cloud's point nearest it."""
        return self.policy.reference_point(batch["xyz"], batch["pose"][:, :3, 3])

    def forward(
        self,
        batch: dict[str, Any],
        ground_truth_roi: bool = False,
        ground_truth_pool: bool = False,
        roi_jitter: float = 0.0,
    ) -> PolicyOutput:
        target = self.reference_point(batch)
        roi_center = target + roi_jitter * torch.randn_like(target) if ground_truth_roi else None
        return self.policy(
            batch["xyz"],
            batch["rgb"],
            roi_center=roi_center,
            orientation_center=target if ground_truth_roi else None,
            pool_center=target if ground_truth_pool else None,
        )

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        h = self.hparams
        out = self(
            batch,
            ground_truth_roi=h.roi_reference == "ground_truth",
            ground_truth_pool=h.pool_reference == "ground_truth",
            roi_jitter=h.roi_jitter,
        )
        terms = policy_loss(
            out,
            batch["pose"],
            batch.get("direction"),
            h.axis_weight,
            position_only=self.current_epoch < h.position_warmup_epochs,
            heatmap_weight=h.heatmap_weight,
            heatmap_sigma=h.heatmap_sigma,
            translation_heatmap_weight=h.translation_heatmap_weight,
            axis_field_weight=h.axis_field_weight,
            anchor_target=self.reference_point(batch) if self.policy.config.anchor else None,
        )
        bs = len(batch["xyz"])
        self.log_dict({f"train/{k}": v for k, v in terms.items()}, batch_size=bs, prog_bar=False)
        self.log("train/loss", terms["total"], batch_size=bs, prog_bar=True)
        return terms["total"]

    def validation_step(self, batch: dict[str, Any], batch_idx: int) -> None:
        out = self(batch)
        target = batch["pose"].to(out.translation.dtype)
        bs = len(batch["xyz"])
        metrics = {
            "val/geodesic": geodesic_distance(target, out.pose).mean(),
            "val/translation_error": (out.translation - target[:, :3, 3]).norm(dim=-1).mean(),
            "val/rotation_error_deg": rotation_angle(target[:, :3, :3], out.rotation).mean()
            * 180
            / math.pi,
            "val/saliency_error": (out.saliency_point - target[:, :3, 3]).norm(dim=-1).mean(),
        }
        self.log_dict(metrics, batch_size=bs, prog_bar=True)

    def configure_optimizers(self):
        h = self.hparams
        optimizer = torch.optim.Adam(
            [
                {"params": self.policy.saliency.parameters(), "lr": h.lr_saliency},
                {"params": self.policy.translation_net.parameters(), "lr": h.lr_translation},
                {"params": self.policy.orientation.parameters(), "lr": h.lr_orientation},
            ]
        )
        scheduler = torch.optim.lr_scheduler.StepLR(optimizer, h.lr_step_epochs, h.lr_gamma)
        return [optimizer], [scheduler]
