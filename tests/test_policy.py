"""The policy's public API: shapes, proper rotations, batching, predict, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from riemann import PolicyConfig, RiEMannPolicy
from riemann.data.batch import as_point_batch
from riemann.geometry import apply, random_pose
from riemann.policy import TeacherForcing
from riemann.policy.segments import segment_argmax
from riemann.training.module import RiEMannModule


@pytest.fixture(scope="module")
def policy() -> RiEMannPolicy:
    torch.manual_seed(0)
    return RiEMannPolicy.from_yaml("conf/model/cpu.yaml", {"direction": True}).eval()


def cloud(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return (0.2 * rng.random((n, 3))).astype(np.float32), rng.random((n, 3)).astype(np.float32)


def test_outputs_and_dtype(policy):
    xyz, rgb = cloud()
    with torch.no_grad():
        out = policy(torch.from_numpy(xyz)[None], torch.from_numpy(rgb)[None])
    assert out.translation.shape == (1, 3) and out.rotation.shape == (1, 3, 3)
    assert out.direction.shape == (1, 3) and out.saliency_point.shape == (1, 3)
    assert out.translation.dtype == torch.float32
    assert torch.allclose(torch.linalg.det(out.rotation), torch.ones(1), atol=1e-5)


def test_padding_mask_equals_list_of_clouds(policy):
    (x1, c1), (x2, c2) = cloud(150, 1), cloud(220, 2)
    xyz = torch.zeros(2, 220, 3)
    rgb = torch.zeros(2, 220, 3)
    mask = torch.zeros(2, 220, dtype=torch.bool)
    xyz[0, :150], rgb[0, :150], mask[0, :150] = torch.from_numpy(x1), torch.from_numpy(c1), True
    xyz[1], rgb[1], mask[1] = torch.from_numpy(x2), torch.from_numpy(c2), True
    with torch.no_grad():
        padded = policy(xyz, rgb, mask)
        listed = policy(
            [torch.from_numpy(x1), torch.from_numpy(x2)],
            [torch.from_numpy(c1), torch.from_numpy(c2)],
        )
        alone = policy([torch.from_numpy(x2)], [torch.from_numpy(c2)])
    assert torch.allclose(padded.translation, listed.translation, atol=1e-6)
    assert torch.allclose(padded.rotation, listed.rotation, atol=1e-5)
    assert torch.allclose(listed.translation[1], alone.translation[0], atol=1e-6)


def test_rotation_is_proper_for_degenerate_network_outputs():
    policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml").double().eval()
    with torch.no_grad():
        for p in policy.orientation.readout.parameters():
            p.zero_()  # every type-1 field is exactly zero
        xyz, rgb = cloud()
        out = policy([torch.from_numpy(xyz).double()], [torch.from_numpy(rgb).double()])
    R = out.rotation[0]
    assert torch.isfinite(R).all()
    assert torch.allclose(R.T @ R, torch.eye(3, dtype=R.dtype), atol=1e-6)
    assert torch.linalg.det(R).item() == pytest.approx(1.0, abs=1e-6)


def test_predict_preprocesses_and_returns_numpy(policy):
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-1.5, 1.5, size=(3000, 3)).astype(np.float32)  # some outside the crop
    xyz[:2000] = 0.2 * rng.random((2000, 3))
    rgb = rng.random((3000, 3)).astype(np.float32)
    pre_xyz, _ = policy.preprocess(xyz, rgb)
    assert len(pre_xyz) == policy.config.preprocess.max_points
    assert np.all(np.abs(pre_xyz) <= 1.0)
    out = policy.predict(xyz, rgb)
    assert out["pose"].shape == (4, 4) and out["direction"].shape == (3,)
    np.testing.assert_allclose(out["pose"][3], [0, 0, 0, 1])


@pytest.mark.parametrize(
    "mutate,message",
    [
        (lambda x, c: (np.where(np.arange(len(x))[:, None] == 3, np.nan, x), c), "NaN"),
        (lambda x, c: (np.where(np.arange(len(x))[:, None] == 3, np.inf, x), c), "infinite"),
        (lambda x, c: (x[:0], c[:0]), "empty"),
        (lambda x, c: (x[:5], c[:5]), "at least"),
        (lambda x, c: (x, c * 255), r"rgb must be finite and lie in \[0, 1\]"),
        (lambda x, c: (x, c[:, :2]), "rgb must have shape"),
        (lambda x, c: (x[:, :2], c), "xyz must have shape"),
    ],
)
def test_bad_clouds_get_clear_errors(policy, mutate, message):
    xyz, rgb = mutate(*cloud())
    with pytest.raises(ValueError, match=message) as e:
        policy.predict(xyz, rgb)
    assert "predict" in str(e.value)
    with pytest.raises(ValueError, match=message):
        policy([torch.as_tensor(xyz)], [torch.as_tensor(rgb)])


def test_a_cloud_emptied_by_a_pre_processing_step_names_the_step(policy):
    """3000 points far outside the workspace are not "an empty cloud", nor 3000 copies of
    one point "a cloud of 1 point": the crop and the sampling emptied them."""
    rgb = np.full((3000, 3), 0.5)
    with pytest.raises(ValueError, match=r"workspace crop .* left 0 of the 3000 points"):
        policy.predict(np.full((3000, 3), 1e308), rgb)
    spaced = {"preprocess": {"spacing": 0.0172, "max_points": None}}
    spaced = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", spaced).eval()
    with pytest.raises(ValueError, match=r"point sampling left 1 of the 3000 points"):
        spaced.predict(np.tile([[0.1, 0.2, 0.3]], (3000, 1)), rgb)


def test_config_errors_name_file_and_key(tmp_path):
    path = tmp_path / "model.yaml"
    path.write_text("saliency: {layers: 2, max_degre: 1}\n")
    with pytest.raises(ValueError, match=r"model.yaml: saliency: unknown key\(s\) \['max_degre'\]"):
        PolicyConfig.from_yaml(path)
    path.write_text("r1: fast\n")
    with pytest.raises(ValueError, match="model.yaml: r1 must be float"):
        PolicyConfig.from_yaml(path)
    path.write_text("orientation_roi: phi\n")
    with pytest.raises(ValueError, match="model.yaml: orientation_roi must be one of"):
        PolicyConfig.from_yaml(path)
    path.write_text("saliency: {channels: 8, heads: 3}\n")
    with pytest.raises(ValueError, match="divisible by heads"):
        PolicyConfig.from_yaml(path)


@pytest.mark.parametrize("orientation_roi", ["saliency", "translation"])
def test_rois_are_centred_as_configured(orientation_roi):
    torch.manual_seed(0)
    policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", {"orientation_roi": orientation_roi})
    xyz, rgb = (torch.from_numpy(a)[None] for a in cloud(400))
    with torch.no_grad():
        out = policy(xyz, rgb)
        teacher = TeacherForcing(roi_center=xyz[:, 0], orientation_center=xyz[:, 1])
        given = policy(xyz, rgb, teacher=teacher)

    def rows(points):
        return {tuple(p) for p in points.xyz.tolist()}

    def region(centre):  # the points within r1 of centre
        inside = (xyz[0] - centre).norm(dim=-1) < policy.config.r1
        return {tuple(p) for p in xyz[0][inside].tolist()}

    psi2_centre = out.translation if orientation_roi == "translation" else out.saliency_point
    assert not torch.allclose(out.translation, out.saliency_point)  # the two centres differ
    assert rows(out.roi) == region(out.saliency_point[0])
    assert rows(out.orientation_roi) == region(psi2_centre[0])
    # Given centres (training with the true ROI) override both, whatever the configuration.
    assert rows(given.roi) == region(xyz[0, 0])
    assert rows(given.orientation_roi) == region(xyz[0, 1])


def test_segment_argmax_takes_the_first_of_ties_per_cloud():
    x = torch.tensor([0.5, 2.0, 2.0, -1.0, 3.0, 3.0, 1.0])
    segment = torch.tensor([0, 0, 0, 1, 1, 1, 2])
    assert segment_argmax(x, segment, 3).tolist() == [1, 4, 6]


class FixedLogits(torch.nn.Module):
    """A stand-in for phi that scores the points as told."""

    def __init__(self, logits: torch.Tensor):
        super().__init__()
        self.logits = logits

    def forward(self, xyz, features, batch):
        return self.logits[:, None]


def test_the_saliency_peak_reads_the_strongest_mode_at_inference_only():
    # Two clusters 30 cm apart; phi puts 2/3 of its mass on the first, 1/3 on the second.
    first = torch.tensor([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.02]])
    xyz = torch.cat([first, first + torch.tensor([0.3, 0.0, 0.0])])
    logits = torch.cat([torch.full((4,), float(np.log(2.0))), torch.zeros(4)])
    policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", {"saliency_peak": 0.05})
    policy.saliency = FixedLogits(logits)
    points = as_point_batch([xyz], [torch.rand(8, 3)])
    whole_mean = 2 / 3 * first.mean(0) + 1 / 3 * (first.mean(0) + torch.tensor([0.3, 0.0, 0.0]))
    policy.eval()
    assert torch.allclose(policy.locate(points)[1][0], first.mean(0), atol=1e-6)
    policy.train()  # the loss's squared error takes the whole cloud's mean
    assert torch.allclose(policy.locate(points)[1][0], whole_mean, atol=1e-6)
    with pytest.raises(ValueError, match="saliency_peak must be positive"):
        PolicyConfig.from_dict({"saliency_peak": 0.0})


def test_overrides_are_merged():
    cfg = PolicyConfig.from_yaml("conf/model/paper.yaml", {"saliency": {"layers": 1}, "r1": 0.3})
    assert cfg.saliency.layers == 1 and cfg.saliency.max_degree == 4 and cfg.r1 == 0.3
    assert cfg.translation.max_degree == 3 and cfg.orientation.radius == 0.07


def test_anchor_offset_turns_with_the_gripper_and_reloads(tmp_path, generator):
    """t = anchor + R t_o keeps the policy equivariant, and the checkpoint carries t_o."""
    module = RiEMannModule("conf/model/cpu.yaml", {"anchor": True})
    policy = module.policy.double().eval()
    policy.anchor_offset.copy_(torch.tensor([0.01, -0.12, 0.05]))
    xyz = 0.15 * torch.rand(160, 3, generator=generator, dtype=torch.float64)
    rgb = torch.rand(160, 3, generator=generator, dtype=torch.float64)
    g = random_pose(3, translation_scale=0.5, generator=generator)
    with torch.no_grad():
        out = policy([xyz] + [apply(p, xyz) for p in g], [rgb] * 4)
    offset = out.rotation @ policy.anchor_offset
    assert torch.allclose(out.translation, out.anchor + offset, atol=1e-12)
    R, t = g[:, :3, :3], g[:, :3, 3]
    assert torch.allclose(out.translation[1:], (R @ out.translation[0]) + t, atol=1e-9)
    assert torch.allclose(out.rotation[1:], R @ out.rotation[0], atol=1e-9)
    checkpoint = {"state_dict": module.state_dict()}
    module.on_save_checkpoint(checkpoint)
    torch.save(checkpoint, tmp_path / "anchor.ckpt")
    loaded = RiEMannPolicy.load(tmp_path / "anchor.ckpt")
    assert loaded.config.anchor
    assert torch.allclose(loaded.anchor_offset.double(), policy.anchor_offset)


def test_the_anchor_lies_on_the_cloud_moves_with_the_target_and_gives_back_its_pose(generator):
    """Calibrated on demos, the anchor t + R c is where the clouds' points nearest the
    targets lie (their median offset), rigidly attached to the target, and t_o = -c maps
    it back to the target exactly: no sampling jitter reaches the translation."""
    policy = RiEMannPolicy.from_yaml("conf/model/cpu.yaml", {"anchor": True}).double()
    poses = random_pose(6, generator=generator).double()
    surface = torch.tensor([0.0, 0.1, 0.0], dtype=torch.float64)  # in the gripper's frame
    clouds = []
    for pose in poses:  # each cloud: the point at the surface offset, and points far off
        near = pose[:3, :3] @ surface + pose[:3, 3]
        far = torch.rand(200, 3, generator=generator, dtype=torch.float64) + 5.0
        clouds.append(torch.cat([near[None], far]))
    policy.calibrate(clouds, poses)
    torch.testing.assert_close(policy.anchor_query, surface)
    torch.testing.assert_close(policy.anchor_offset, -surface)
    anchor = policy.reference_point(poses)
    torch.testing.assert_close(anchor, torch.stack([c[0] for c in clouds]))
    g = random_pose(1, translation_scale=0.5, generator=generator)[0].double()
    moved = policy.reference_point(g @ poses)
    torch.testing.assert_close(moved, anchor @ g[:3, :3].T + g[:3, 3])
    back = anchor + (poses[:, :3, :3] @ policy.anchor_offset[:, None])[..., 0]
    torch.testing.assert_close(back, poses[:, :3, 3])
    # Targets on the cloud (a grasp between its pads) are aimed at directly.
    on = [torch.cat([c, p[None, :3, 3]]) for c, p in zip(clouds, poses, strict=True)]
    policy.calibrate(on, poses)
    assert not policy.anchor_query.any() and not policy.anchor_offset.any()
    torch.testing.assert_close(policy.reference_point(poses), poses[:, :3, 3])


def test_an_anchor_checkpoint_from_before_the_query_point_loads_with_c_zero(tmp_path):
    module = RiEMannModule("conf/model/cpu.yaml", {"anchor": True})
    module.policy.anchor_query.fill_(0.05)
    checkpoint = {"state_dict": module.state_dict()}
    module.on_save_checkpoint(checkpoint)
    del checkpoint["state_dict"]["policy.anchor_query"]  # as written before the query point
    torch.save(checkpoint, tmp_path / "old.ckpt")
    policy = RiEMannPolicy.load(tmp_path / "old.ckpt")
    assert policy.config.anchor and torch.equal(policy.anchor_query, torch.zeros(3))


def test_phi_s_modes_are_its_peaks_strongest_first_and_apart():
    from riemann.policy.model import mode_points

    xyz = torch.tensor([[0.0, 0, 0], [0.01, 0, 0], [0.5, 0, 0], [0.51, 0, 0], [1.0, 0, 0]])
    logits = torch.tensor([5.0, 5.0, 9.0, 1.0, 0.0])
    modes = mode_points(logits, xyz, 5, separation=0.1, radius=0.05)
    # the strongest peak read near it (its neighbour at 1 cm weighs e^-8), then the pair at
    # the origin read as their mean, then the last point; nothing within 10 cm of a mode
    torch.testing.assert_close(modes[:, 0], torch.tensor([0.50000335, 0.005, 1.0]))
    assert len(mode_points(logits, xyz, 2, 0.1, 0.05)) == 2
    with pytest.raises(ValueError, match="modes must be at least 1"):
        mode_points(logits, xyz, 0, 0.1, 0.05)
