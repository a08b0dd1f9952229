"""The policy's typed configuration: every field type is checked where the config is built,
retired options still load from old checkpoints, and a recipe's loss sections merge."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from riemann.data.datamodule import RiEMannDataModule
from riemann.fit import DEFAULT_CONFIGS, RiEMannCLI
from riemann.policy import LossConfig, PolicyConfig
from riemann.policy.config import build_config
from riemann.training.module import RiEMannModule


@dataclass(frozen=True)
class Inner:
    size: int = 1


@dataclass(frozen=True)
class Every:
    """One field of every kind build_config reads."""

    inner: Inner = field(default_factory=Inner)
    ratio: float = 0.5
    flag: bool = False
    name: str = "x"
    mode: Literal["a", "b"] = "a"
    budget: int | None = None
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)


def test_build_config_reads_every_field_type():
    built = build_config(
        Every,
        {
            "inner": {"size": 3},
            "ratio": 2,
            "flag": True,
            "name": "y",
            "mode": "b",
            "budget": None,
            "centre": [1, 2, 3],
        },
        "test",
    )
    assert built == Every(Inner(3), 2.0, True, "y", "b", None, (1.0, 2.0, 3.0))
    assert isinstance(built.ratio, float) and isinstance(built.centre[0], float)


@pytest.mark.parametrize(
    "data, message",
    [
        ({"inner": 3}, r"test: inner must be a mapping"),
        ({"inner": {"size": 1.5}}, r"test: inner: size must be int, got 1.5"),
        ({"ratio": True}, r"test: ratio must be float, got True \(bool\)"),
        ({"flag": 1}, r"test: flag must be bool, got 1"),
        ({"mode": "c"}, r"test: mode must be one of \['a', 'b'\], got 'c'"),
        ({"budget": "many"}, r"test: budget must be int"),
        ({"centre": [1, 2]}, r"test: centre must be a list of 3 values"),
        ({"centre": [1, 2, "z"]}, r"test: centre\[2\] must be float"),
        ({"size": 1}, r"test: unknown key\(s\) \['size'\]"),
    ],
)
def test_build_config_names_the_field_and_what_it_expected(data, message):
    with pytest.raises(ValueError, match=message):
        build_config(Every, data, "test")


def test_a_field_type_it_cannot_read_is_a_programming_error():
    @dataclass(frozen=True)
    class Odd:
        items: list[int] = field(default_factory=list)

    with pytest.raises(TypeError, match="cannot read fields of type"):
        build_config(Odd, {"items": [1]}, "test")


def test_retired_options_load_at_their_kept_value_only():
    data = PolicyConfig().to_dict()
    assert PolicyConfig.from_dict({**data, "offset": False}, "old.ckpt") == PolicyConfig()
    with pytest.raises(ValueError, match=r"old.ckpt: option 'offset' was removed"):
        PolicyConfig.from_dict({**data, "offset": True}, "old.ckpt")


def test_unknown_backbone_and_bad_loss_weights_are_errors():
    with pytest.raises(ValueError, match=r"m: backbone must be one of \['so2', 'tp'\]"):
        PolicyConfig.from_dict({"backbone": "mlp"}, "m")
    with pytest.raises(ValueError, match="loss axis_weight must be >= 0"):
        LossConfig(axis_weight=-1.0)
    with pytest.raises(ValueError, match="heatmap_sigma must be positive"):
        LossConfig(heatmap_sigma=0.0)


def test_a_recipe_on_top_merges_its_loss_into_the_defaults(tmp_path):
    """A recipe that names one loss field changes it alone: grasp.yaml's others stay."""
    recipe = tmp_path / "stronger_heatmap.yaml"
    recipe.write_text("model:\n  loss: {heatmap_weight: 0.05}\n")
    cli = RiEMannCLI(
        RiEMannModule,
        RiEMannDataModule,
        args=["--config", str(recipe)],
        run=False,
        parser_kwargs={"default_config_files": [str(p) for p in DEFAULT_CONFIGS]},
    )
    assert cli.model.loss == LossConfig(
        axis_weight=0.1, heatmap_weight=0.05, translation_heatmap_weight=0.01, axis_field_weight=1.0
    )
    assert cli.model.hparams["loss"]["heatmap_weight"] == 0.05
