"""LightningModule around the policy: teacher forcing, the loss, per-network learning
rates, the position-only warm-up, and validation by SE(3) geodesic distance."""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import lightning as L
import torch

from riemann.geometry import geodesic_distance, rotation_angle
from riemann.policy import (
    LossConfig,
    PolicyConfig,
    PolicyOutput,
    RiEMannPolicy,
    TeacherForcing,
    policy_loss,
)
from riemann.policy.config import build_config

ANCHOR_STEPS = 2  # re-anchorings of the query point: the spread settles after one


def _plain(value: Any) -> Any:
    """Tuples to lists, recursively, so the configuration reads back from YAML as written."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


class RiEMannModule(L.LightningModule):
    """Trains :class:`RiEMannPolicy`; the checkpoint carries the resolved policy config.

    ``model_config`` and ``model_overrides``: the policy (:class:`PolicyConfig`);
    ``loss``: its weights (:class:`LossConfig`). Teacher forcing, as in the authors'
    code: both ROIs and psi2's pooling are centred on the target in training (psi2 pools
    at psi1's prediction, so that it learns correct axes wherever psi1 points), psi1's
    ROI moved by Gaussian noise of ``roi_jitter`` metres per axis so that psi1 learns to
    find the target from ROIs as far off as phi's at inference. With the policy's
    ``anchor: true``, the anchor (each training cloud's point nearest the target) replaces
    the target as phi's and psi1's label and as the ROIs' centre, and the policy's offset
    t_o is set at the start of training to the training demos' mean of R^T (t - a).
    The first ``position_warmup_epochs`` train positions only. Validation always uses
    predictions.
    """

    def __init__(
        self,
        model_config: str = "conf/model/cpu.yaml",
        model_overrides: dict[str, Any] | None = None,
        loss: LossConfig | None = None,
        lr_saliency: float = 1e-3,
        lr_translation: float = 5e-4,
        lr_orientation: float = 5e-4,
        lr_step_epochs: int = 50,
        lr_gamma: float = 0.5,
        position_warmup_epochs: int = 1,
        roi_jitter: float = 0.0,
    ):
        super().__init__()
        config = PolicyConfig.from_yaml(model_config, model_overrides)
        if isinstance(loss, dict):  # read back from a checkpoint's hyper-parameters
            loss = build_config(LossConfig, loss, "model.loss")
        self.loss = loss or LossConfig()
        self.save_hyperparameters(ignore=["loss"])
        self.hparams["loss"] = asdict(self.loss)  # plain values: checkpoints load weights-only
        self.policy = RiEMannPolicy(config)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        # The resolved configuration travels with the weights: load() needs no YAML file.
        checkpoint["policy_config"] = _plain(self.policy.config.to_dict())

    def on_train_start(self) -> None:
        """With ``anchor: true``, the anchor's query point c and the offset t_o from the
        training demos before the first step (constants of the task, not weights): c is
        the median over the demos of R^T (a - t), re-anchored ``ANCHOR_STEPS`` times from
        the point nearest the target itself, and t_o their mean of R^T (t - a)."""
        if not self.policy.config.anchor:
            return
        dataset = self.trainer.train_dataloader.dataset
        items = [dataset[i] for i in range(len(dataset))]
        pose = torch.stack([it["pose"] for it in items])
        R_T, t = pose[:, :3, :3].transpose(-1, -2), pose[:, :3, 3]
        xyz = [it["xyz"].to(t.dtype) for it in items]

        def in_gripper(v: torch.Tensor) -> torch.Tensor:
            return (R_T @ v[..., None])[..., 0]

        self.policy.anchor_query.zero_()
        for _ in range(ANCHOR_STEPS):
            a = self.policy.reference_point(xyz, pose)
            self.policy.anchor_query.copy_(in_gripper(a - t).median(0).values)
        a = self.policy.reference_point(xyz, pose)
        self.policy.anchor_offset.copy_(in_gripper(t - a).mean(0))

    def reference_point(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, 3) the ground-truth centre and label of phi and psi1: the target's
        translation, or with ``anchor: true`` each cloud's anchor."""
        return self.policy.reference_point(batch["xyz"], batch["pose"])

    def forward(self, batch: dict[str, Any], teacher: TeacherForcing | None = None) -> PolicyOutput:
        return self.policy(batch["xyz"], batch["rgb"], teacher=teacher)

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        reference = self.reference_point(batch)
        out = self(batch, TeacherForcing.on(reference, self.hparams.roi_jitter))
        terms = policy_loss(
            out,
            batch["pose"],
            batch.get("direction"),
            self.loss,
            position_only=self.current_epoch < self.hparams.position_warmup_epochs,
            anchor_target=reference if self.policy.config.anchor else None,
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
        self.log_dict(metrics, batch_size=bs, prog_bar=True, sync_dist=True)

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
