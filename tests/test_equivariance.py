"""SE(3) equivariance of the whole policy in float64, for every preset and backbone."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from riemann import RiEMannPolicy
from riemann.geometry import apply, random_pose
from riemann.nn import BACKBONES, BackboneConfig, build_backbone

from .helpers import float64_default

PRESETS = {
    "cpu": ("conf/model/cpu.yaml", 160, {}),
    # The paper preset on a small cloud (each network is the Table 4 row).
    "paper": ("conf/model/paper.yaml", 40, {"preprocess": {"max_points": 40}}),
}
MOTIONS = 5


def scene(n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """A compact random cloud (about 15 cm across) so every radius sees neighbours."""
    xyz = 0.15 * torch.rand(n, 3, generator=generator, dtype=torch.float64)
    rgb = torch.rand(n, 3, generator=generator, dtype=torch.float64)
    return xyz, rgb


@pytest.mark.parametrize("backbone", sorted(BACKBONES))
@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("direction", [False, True])
def test_policy_is_equivariant(preset, backbone, direction, generator):
    if preset == "paper" and not direction:
        pytest.skip("the paper preset is slow on a CPU: its direction variant covers more")
    path, n, overrides = PRESETS[preset]
    # The direction variant also turns on the anchor, the cascaded ROIs and the peak reading.
    overrides = {
        **overrides,
        "backbone": backbone,
        "direction": direction,
        "anchor": direction,
        "orientation_roi": "translation" if direction else "saliency",
        "saliency_peak": 0.05 if direction else None,
    }
    with float64_default():  # e3nn bakes its Clebsch-Gordan constants at construction
        policy = RiEMannPolicy.from_yaml(path, overrides).double().eval()
    xyz, rgb = scene(n, generator)
    g = random_pose(MOTIONS, translation_scale=0.5, generator=generator)
    # One batch: the original cloud and its MOTIONS rigidly moved copies.
    clouds = [xyz] + [apply(g[i], xyz) for i in range(MOTIONS)]
    with torch.no_grad():
        out = policy(clouds, [rgb] * (MOTIONS + 1))
    R, t = g[:, :3, :3], g[:, :3, 3]

    def moved(p):  # (3,) point of the original cloud under each motion -> (MOTIONS, 3)
        return (R @ p)[..., 0] + t if p.ndim == 2 else (R @ p[:, None])[..., 0] + t

    tol = 1e-9  # round-off level in float64; the contract asks for 1e-6
    assert torch.allclose(out.translation[1:], moved(out.translation[0]), atol=tol)
    assert torch.allclose(out.saliency_point[1:], moved(out.saliency_point[0]), atol=tol)
    assert torch.allclose(out.rotation[1:], R @ out.rotation[0], atol=tol)
    if direction:
        assert torch.allclose(out.direction[1:], (R @ out.direction[0][:, None])[..., 0], atol=tol)
    else:
        assert out.direction is None
    # Type-0 outputs are invariant: the saliency logits of every copy are the same.
    logits = out.saliency_logits.reshape(MOTIONS + 1, n)
    assert torch.allclose(logits[1:], logits[:1].expand(MOTIONS, n), atol=tol)


@pytest.mark.parametrize("backbone", sorted(BACKBONES))
@pytest.mark.parametrize("max_degree", [1, 2, 3])
def test_backbone_fields_turn_by_wigner_d(backbone, max_degree, generator):
    from e3nn import o3

    cfg = BackboneConfig(
        layers=2, max_degree=max_degree, channels=4, heads=2, radius=0.08, max_neighbors=12
    )
    irreps_out = o3.Irreps("2x0e + 2x1e + 1x2e")
    with float64_default():
        net = build_backbone(backbone, "4x0e", irreps_out, cfg).double()
    xyz, rgb = scene(120, generator)
    feats = torch.cat([rgb, torch.ones_like(rgb[:, :1])], -1)
    with torch.no_grad():
        base = net(xyz, feats)
        for T in random_pose(MOTIONS, generator=generator):
            with float64_default():  # e3nn builds Wigner-D from default-dtype generators
                D = irreps_out.D_from_matrix(T[:3, :3])
            assert torch.allclose(net(apply(T, xyz), feats), base @ D.T, atol=1e-9)


def test_predict_over_turns_of_an_exactly_equivariant_policy_changes_nothing(generator):
    """Every point kept (no budget), the float64 policy is exactly equivariant, so the
    turned scenes' predictions, turned back, all agree with the scene's own: a wrong
    turn-back (a transpose, the centre) would scatter them."""
    overrides = {"direction": True, "anchor": True, "preprocess": {"max_points": None}}
    with float64_default():
        policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", overrides).double().eval()
    xyz, rgb = (a.numpy() for a in scene(160, generator))
    xyz += [0.4, -0.2, 0.1]  # turns are about the cloud's centre, not the origin
    one = policy.predict(xyz, rgb)
    turned = policy.predict(xyz, rgb, turns=4)
    for key in ("pose", "direction", "saliency_point"):
        np.testing.assert_allclose(turned[key], one[key], atol=1e-8, err_msg=key)


@pytest.mark.parametrize(
    "sampling", [{"spacing": 0.03}, {"max_points": 150}, {"spacing": 0.02, "max_points": 200}]
)
def test_predict_commutes_with_rigid_motions(sampling, generator):
    """The whole ``predict`` (crop, farthest-point sampling from the central point, the
    networks) on a scene and on rigid motions of it, as a robot would see them: no voxel
    grid on world axes, points in general position and in the ball the crop keeps under
    any motion, shuffled, since a camera gives no order. Poses related by the motion."""
    overrides = {
        "direction": True,
        "anchor": True,
        "saliency_peak": 0.05,
        "preprocess": {"voxel_size": None, "max_points": None, **sampling},
    }
    with float64_default():
        policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", overrides).double().eval()
    xyz, rgb = (a.numpy() for a in scene(400, generator))
    xyz += [0.3, -0.2, 0.1]
    base = policy.predict(xyz, rgb, refine=False)
    order = np.random.default_rng(0)
    for g in random_pose(MOTIONS, translation_scale=0.1, generator=generator).numpy():
        shuffle = order.permutation(len(xyz))
        moved = policy.predict(xyz[shuffle] @ g[:3, :3].T + g[:3, 3], rgb[shuffle], refine=False)
        np.testing.assert_allclose(moved["pose"], g @ base["pose"], atol=1e-6)
        np.testing.assert_allclose(moved["direction"], g[:3, :3] @ base["direction"], atol=1e-6)


def test_the_readings_of_phi_s_modes_move_with_the_cloud(generator):
    with float64_default():
        policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", {"saliency_peak": 0.05})
    policy = policy.double().eval()
    xyz, rgb = scene(300, generator)
    base = policy.read_modes(xyz, rgb, 4)
    assert len(base.translation) > 1
    for g in random_pose(MOTIONS, generator=generator):
        moved = policy.read_modes(apply(g, xyz), rgb, 4)
        torch.testing.assert_close(moved.pose, g @ base.pose, atol=1e-9, rtol=0)
