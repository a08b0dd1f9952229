"""The policy's configuration: a typed dataclass tree read from a model YAML.

The YAML's top-level keys are ``saliency``, ``translation``, ``orientation`` (each a
:class:`~riemann.nn.BackboneConfig`), ``r1``, ``r2``, ``backbone``, ``direction`` and the
optional ``offset``, ``anchor``, ``orientation_roi``, ``min_roi_points`` and
``preprocess``. Unknown keys are errors, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from riemann.data.pointcloud import PreprocessConfig
from riemann.nn.backbone import BackboneConfig

ORIENTATION_ROIS = ("saliency", "translation")
CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


@dataclass(frozen=True)
class PolicyConfig:
    """Everything needed to build a :class:`~riemann.model.RiEMannPolicy`."""

    saliency: BackboneConfig = field(default_factory=BackboneConfig)
    translation: BackboneConfig = field(default_factory=BackboneConfig)
    orientation: BackboneConfig = field(default_factory=BackboneConfig)
    r1: float = 0.2
    r2: float = 0.02
    backbone: str = "tp"
    direction: bool = False
    offset: bool = False
    anchor: bool = False  # aim phi and psi1 at a cloud point, add a gripper-frame offset: model.py
    orientation_roi: str = "saliency"  # centre of psi2's ROI at inference: see model.py
    min_roi_points: int = 16
    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)

    def __post_init__(self) -> None:
        if not 0 < self.r2 <= self.r1:
            raise ValueError(f"need 0 < r2 <= r1, got r1={self.r1}, r2={self.r2}")
        if self.orientation_roi not in ORIENTATION_ROIS:
            raise ValueError(
                f"orientation_roi must be one of {ORIENTATION_ROIS}, got {self.orientation_roi!r}"
            )
        if self.min_roi_points < 1:
            raise ValueError(f"min_roi_points must be >= 1, got {self.min_roi_points}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "model config") -> PolicyConfig:
        """Build from a plain dict (as read from YAML); errors name ``source`` and the key."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: expected a mapping, got {type(data).__name__}")
        return _build(cls, data, source)

    @classmethod
    def from_yaml(cls, path: str | Path, overrides: dict[str, Any] | None = None) -> PolicyConfig:
        """Read a model YAML, deep-merge ``overrides`` (same shape) into it, validate."""
        path = resolve_config_path(path)
        with open(path) as f:
            data = yaml.safe_load(f) or {}
        if not isinstance(data, dict):
            raise ValueError(f"{path}: expected a mapping at the top level")
        return cls.from_dict(deep_merge(data, overrides or {}), source=str(path))


def resolve_config_path(path: str | Path) -> Path:
    """``path`` as given, else relative to the repository's ``conf/`` folder."""
    p = Path(path)
    if p.exists():
        return p
    for candidate in (CONF_DIR / p, CONF_DIR.parent / p):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"config file not found: {path} (also looked in {CONF_DIR})")


def deep_merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``base`` with ``overrides`` merged in, recursively for nested mappings."""
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _build(cls: type, data: dict[str, Any], where: str):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; expected some of {sorted(fields)}")
    kwargs = {}
    for name, value in data.items():
        kind = fields[name].type
        nested = {"BackboneConfig": BackboneConfig, "PreprocessConfig": PreprocessConfig}.get(kind)
        if nested is not None:
            if not isinstance(value, dict):
                raise ValueError(f"{where}: {name} must be a mapping, got {value!r}")
            kwargs[name] = _build(nested, value, f"{where}: {name}")
        else:
            kwargs[name] = _check_scalar(value, kind, f"{where}: {name}")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from e


_SCALAR_TYPES = {
    "int": (int,),
    "float": (int, float),
    "bool": (bool,),
    "str": (str,),
    "float | None": (int, float, type(None)),
    "int | None": (int, type(None)),
}


def _check_scalar(value: Any, kind: str, where: str) -> Any:
    if kind == "tuple[float, float, float]":
        if not (isinstance(value, list | tuple) and len(value) == 3):
            raise ValueError(f"{where} must be a list of 3 numbers, got {value!r}")
        return tuple(float(v) for v in value)
    allowed = _SCALAR_TYPES[kind]
    is_bool = isinstance(value, bool)
    if not isinstance(value, allowed) or (is_bool and bool not in allowed):
        raise ValueError(f"{where} must be {kind}, got {value!r} ({type(value).__name__})")
    return float(value) if kind == "float" else value
