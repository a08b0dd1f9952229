"""LightningModule around a policy: its loss, per-network learning rates, the
position-only warm-up, and validation by SE(3) geodesic distance.

The policy is what the model YAML's ``policy`` key names (:data:`riemann.policy.POLICIES`:
RiEMann, or the non-equivariant PointNet++ baseline); the module asks it for its loss
(``training_loss``), its constants from the demos (``calibrate``) and its parameter
groups, so that one module and one CLI train either.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import EMAWeightAveraging

from riemann.geometry import geodesic_distance, rotation_angle
from riemann.policy import LossConfig, PolicyOutput, policy_from_yaml
from riemann.policy.config import build_config


def _plain(value: Any) -> Any:
    """Tuples to lists, recursively, so the configuration reads back from YAML as written."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


class RiEMannModule(L.LightningModule):
    """Trains the policy of ``model_config``; the checkpoint carries its name and resolved
    configuration.

    ``model_config`` and ``model_overrides``: the policy's YAML and changes to it;
    ``loss``: the loss weights (:class:`LossConfig`). ``roi_jitter``, ``pool_jitter``:
    RiEMann's teacher forcing noise (:meth:`riemann.policy.RiEMannPolicy.training_loss`).
    The first ``position_warmup_epochs`` train positions only. Validation always uses predictions.
    ``ema_decay``: validate and save an exponential moving average of the weights
    (Lightning's :class:`~lightning.pytorch.callbacks.EMAWeightAveraging`), not the last
    step's: from 10 demos, one step moves the weights far (the validation D_geo jumps by
    0.1-0.2 between epochs), and two trainings of one recipe differed by 4 of 10 new mugs.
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
        pool_jitter: float = 0.0,
        ema_decay: float | None = None,
    ):
        super().__init__()
        if ema_decay is not None and not 0 < ema_decay < 1:
            raise ValueError(f"model.ema_decay must be in (0, 1) or null, got {ema_decay}")
        if isinstance(loss, dict):  # read back from a checkpoint's hyper-parameters
            loss = build_config(LossConfig, loss, "model.loss")
        self.loss = loss or LossConfig()
        self.save_hyperparameters(ignore=["loss"])
        self.hparams["loss"] = asdict(self.loss)  # plain values: checkpoints load weights-only
        self.policy = policy_from_yaml(model_config, model_overrides)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        # The policy's name and resolved configuration travel with the weights: loading
        # needs no YAML file.
        checkpoint["policy"] = self.policy.name
        checkpoint["policy_config"] = _plain(self.policy.config.to_dict())
        checkpoint.update(self.policy.template_state())

    def on_train_start(self) -> None:
        """The policy's constants from the training demos (RiEMann's anchor: constants in
        the gripper frame, so a sample's augmentation does not change them), from the
        clouds as recorded where the data module has them (the training samples
        otherwise), then its registration templates from those demos."""
        demos = getattr(self.trainer.datamodule, "train_demos", None)
        if demos:
            clouds = [torch.as_tensor(d.xyz, dtype=torch.float64) for d in demos]
            pose = torch.as_tensor(np.stack([d.pose for d in demos]), dtype=torch.float64)
        else:
            dataset = self.trainer.train_dataloader.dataset
            items = [dataset[i] for i in range(len(dataset))]
            clouds, pose = [it["xyz"] for it in items], torch.stack([it["pose"] for it in items])
        self.policy.calibrate(clouds, pose)
        if demos:
            self.policy.build_templates(demos)

    def forward(self, batch: dict[str, Any]) -> PolicyOutput:
        return self.policy(batch["xyz"], batch["rgb"])

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> torch.Tensor:
        terms = self.policy.training_loss(
            batch,
            self.loss,
            position_only=self.current_epoch < self.hparams.position_warmup_epochs,
            roi_jitter=self.hparams.roi_jitter,
            pool_jitter=self.hparams.pool_jitter,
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

    def configure_callbacks(self) -> list[L.Callback]:
        """The weight average, where ``ema_decay`` asks for one."""
        if self.hparams.ema_decay is None:
            return []
        return [EMAWeightAveraging(decay=self.hparams.ema_decay)]

    def configure_optimizers(self):
        h = self.hparams
        groups = self.policy.parameter_groups()
        optimizer = torch.optim.Adam(
            [{"params": params, "lr": h[f"lr_{name}"]} for name, params in groups.items()]
        )
        scheduler = torch.optim.lr_scheduler.StepLR(optimizer, h.lr_step_epochs, h.lr_gamma)
        return [optimizer], [scheduler]
