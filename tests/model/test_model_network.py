"""ScenePredictor behaviour: invariances, masking, route conditioning, SPD covariances."""

from __future__ import annotations

import math

import pytest
import torch
from model_configs import tiny_net
from scene_factory import make_scene_inputs

from mind.data.features import relative_pose_encoding
from mind.metrics import prediction
from mind.model.baselines import ConstantVelocityConfig, ConstantVelocityPredictor
from mind.model.network import NetworkConfig, ScenePredictor, bernstein_basis
from mind.types import DT_S, MAX_CURVATURE_PER_M, ObjectType


def _build(**overrides) -> ScenePredictor:
    torch.manual_seed(0)
    cfg = {k: v for k, v in tiny_net(**overrides)["config"].items() if k != "_target_"}
    return ScenePredictor(NetworkConfig(**cfg)).eval()


def _transform_poses(pose: torch.Tensor, theta: float, t: tuple[float, float]) -> torch.Tensor:
    c, s = math.cos(theta), math.sin(theta)
    x = c * pose[..., 0] - s * pose[..., 1] + t[0]
    y = s * pose[..., 0] + c * pose[..., 1] + t[1]
    return torch.stack([x, y, pose[..., 2] + theta], -1)


@pytest.mark.parametrize("num_neighbors", [0, 5], ids=["full", "knn"])
def test_prediction_invariant_to_rigid_motion_of_scene(num_neighbors: int) -> None:
    net = _build(num_neighbors=num_neighbors)
    x = make_scene_inputs(batch=2, agents=6, lanes=8, seed=3)
    theta, t = 1.1, (37.5, -81.2)
    agent_pose = _transform_poses(x.agent_pose.double(), theta, t).float()
    lane_pose = _transform_poses(x.lane_pose.double(), theta, t).float()
    mask = torch.cat([x.agent_mask, x.lane_mask], 1)
    moved = x.replace(agent_pose=agent_pose, lane_pose=lane_pose,
                      rpe=relative_pose_encoding(torch.cat([agent_pose, lane_pose], 1), mask))
    with torch.no_grad():
        ref = net(x).to_scene_frame(x.agent_pose)
        out = net(moved).to_scene_frame(moved.agent_pose)
    rot = torch.tensor([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    expected_means = ref.means @ rot.T + torch.tensor(t)
    valid = x.agent_mask[:, None, :, None].expand(ref.means.shape[:-1])
    assert (out.means - expected_means)[valid].abs().max() < 1e-4
    assert (out.covs - rot @ ref.covs @ rot.T)[valid].abs().max() < 1e-4
    torch.testing.assert_close(out.logits, ref.logits, atol=1e-5, rtol=0)


def test_history_steps_reads_only_the_most_recent_steps() -> None:
    net = _build(history_steps=7)
    x = make_scene_inputs(batch=2, agents=5, lanes=6, seed=8)
    plain = _build()  # the same weights (same seed), reading the whole history
    older = x.agent_hist.clone()
    older[:, :, :-7, :6] += torch.randn(older[:, :, :-7, :6].shape, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        out = net(x)
        torch.testing.assert_close(net(x.replace(agent_hist=older)).means, out.means)  # older steps unread
        ref = plain(x.replace(agent_hist=x.agent_hist[:, :, -7:]))
    torch.testing.assert_close(out.means, ref.means)
    torch.testing.assert_close(out.logits, ref.logits)


def test_padding_tokens_do_not_influence_real_agents() -> None:
    net = _build(num_neighbors=6)
    x = make_scene_inputs(batch=2, agents=6, lanes=8, seed=4)
    gen = torch.Generator().manual_seed(0)
    pad_a, pad_l = ~x.agent_mask, ~x.lane_mask
    tok_pad = torch.cat([pad_a, pad_l], 1)
    pair_pad = (tok_pad[:, :, None] | tok_pad[:, None, :])[..., None]
    noisy_rpe = x.rpe + torch.randn(x.rpe.shape, generator=gen).abs() * pair_pad
    garbage = x.replace(
        agent_hist=x.agent_hist + torch.randn(x.agent_hist.shape, generator=gen) * pad_a[..., None, None],
        lane_points=x.lane_points + torch.randn(x.lane_points.shape, generator=gen) * pad_l[..., None, None],
        rpe=noisy_rpe,
    )
    with torch.no_grad():
        ref, out = net(x), net(garbage)
    valid = x.agent_mask[:, None].expand(ref.means.shape[:3])
    torch.testing.assert_close(out.means[valid], ref.means[valid], atol=1e-5, rtol=0)
    torch.testing.assert_close(out.logits, ref.logits, atol=1e-5, rtol=0)


def test_nearest_neighbour_attention_with_all_tokens_equals_full_attention() -> None:
    x = make_scene_inputs(batch=2, agents=5, lanes=6, seed=5)
    with torch.no_grad():
        full = _build(num_neighbors=0)(x)
        knn = _build(num_neighbors=10)(x)  # N = 11 tokens, 9 or 10 real per scene -> all real ones
    torch.testing.assert_close(knn.means, full.means, atol=5e-5, rtol=1e-5)  # float32 over a 60-step rollout


def test_route_command_changes_only_the_ego() -> None:
    net = _build()
    with torch.no_grad():  # make the route injection clearly non-zero
        for p in net.route_inject.parameters():
            p.add_(torch.randn_like(p) * 0.5)
    x = make_scene_inputs(batch=2, agents=6, lanes=8, seed=6)
    with torch.no_grad():
        cond, uncond = net(x, use_route=True), net(x, use_route=False)
        masked = net(x.replace(route_mask=torch.zeros(2, dtype=torch.bool)), use_route=True)
    assert (cond.means[:, :, 0] - uncond.means[:, :, 0]).abs().max() > 1e-3
    torch.testing.assert_close(cond.means[:, :, 1:], uncond.means[:, :, 1:], atol=0, rtol=0)
    torch.testing.assert_close(masked.means, uncond.means, atol=0, rtol=0)
    torch.testing.assert_close(masked.logits, uncond.logits, atol=0, rtol=0)


def test_covariances_spd_and_growing_and_shapes() -> None:
    net = _build()
    with torch.no_grad():
        net.traj_head.net[-1].bias.add_(torch.randn_like(net.traj_head.net[-1].bias) * 3)
        pred = net(make_scene_inputs(batch=2, agents=6, lanes=8, seed=7))
    assert pred.means.shape == (2, 3, 6, 60, 2) and pred.covs.shape == (2, 3, 6, 60, 2, 2)
    eig = torch.linalg.eigvalsh(pred.covs.double())
    assert eig.min() >= 0.05**2 * (1 - 1e-4)
    torch.testing.assert_close(pred.covs, pred.covs.transpose(-1, -2))
    growth = torch.linalg.eigvalsh((pred.covs[..., 1:, :, :] - pred.covs[..., :-1, :, :]).double())
    assert growth.min() >= -1e-6 * pred.covs.abs().max()  # each step adds a PSD action covariance (float32)
    assert torch.isfinite(pred.logits).all() and pred.logits.shape == (2, 3)


def test_bernstein_basis_is_a_convex_blend_that_reproduces_polynomials() -> None:
    basis = bernstein_basis(5, 60).double()
    assert basis.shape == (60, 6) and basis.min() >= 0
    torch.testing.assert_close(basis.sum(1), torch.ones(60, dtype=torch.float64), atol=1e-6, rtol=0)
    tau = (torch.arange(60, dtype=torch.float64) + 0.5) / 60
    # control points i / n reproduce the identity (linear precision of the Bernstein basis)
    torch.testing.assert_close(basis @ (torch.arange(6, dtype=torch.float64) / 5), tau, atol=1e-6, rtol=0)


def _kinematic_scene(seed: int):
    """Scenes whose agents are of every type, moving and standing."""
    x = make_scene_inputs(batch=2, agents=8, lanes=8, seed=seed)
    types = torch.arange(x.batch_size * x.num_agents).view(x.batch_size, x.num_agents) % len(ObjectType)
    hist = x.agent_hist.clone()
    hist[:, 1, -1, 4:6] = 0.2 * hist[:, 1, -1, 4:6] / hist[:, 1, -1, 4:6].norm(dim=-1, keepdim=True).clamp(min=1e-6)
    return x.replace(agent_type=types.to(x.agent_type.dtype), agent_hist=hist)


def test_kinematic_futures_keep_the_plausibility_limits_whatever_the_head_outputs(monkeypatch) -> None:
    """Large random head outputs: every predicted mean step keeps the metric's acceleration and
    curvature limits (the total turn is not bounded by construction, so the loop check is off here)."""
    monkeypatch.setattr(prediction, "MAX_TURN_RAD", math.inf)
    net = _build()
    x = _kinematic_scene(seed=9)
    with torch.no_grad():
        for p in net.traj_head.parameters():
            p.add_(torch.randn_like(p) * 3)
        pred = net(x)
    last = x.agent_hist[:, :, -1]
    v0 = (last[..., 4:6] * (last[..., 6:7] > 0.5)).numpy()
    for b in range(x.batch_size):
        idx = torch.nonzero(x.agent_mask[b]).squeeze(1)
        means = pred.means[b][:, idx].transpose(0, 1).numpy()  # [M, K, F, 2]
        ok = prediction.plausible_steps(means, v0[b, idx.numpy()], x.agent_type[b, idx].numpy())
        assert ok.all(), f"scene {b}: {int((~ok).sum())} implausible steps"
    # and the curvature is used: a vehicle is bounded by its 4 m radius, not by the free limit
    assert net.curvature_limit[int(ObjectType.VEHICLE)] == pytest.approx(0.95 * MAX_CURVATURE_PER_M[ObjectType.VEHICLE])


def test_kinematic_decoder_with_zero_controls_is_constant_velocity() -> None:
    net = _build()
    x = _kinematic_scene(seed=10)
    with torch.no_grad():
        for p in net.traj_head.net[-1].parameters():
            p.zero_()
        pred = net(x)
    last = x.agent_hist[:, :, -1]
    v0 = last[..., 4:6] * (last[..., 6:7] > 0.5)
    moving = (v0.norm(dim=-1) > 0.5) & x.agent_mask
    t = torch.arange(1, 61, dtype=torch.float32) * DT_S
    expected = v0[:, None, :, None, :] * t[:, None]  # [B, 1, A, F, 2]
    diff = (pred.means - expected).norm(dim=-1)  # [B, K, A, F]
    assert diff[moving[:, None].expand(diff.shape[:3])].max() < 1e-3
    # a slow agent (0.2 m/s, below the stationary speed) moves along its heading at its speed along it
    heading = last[:, 1, 2:4]
    along = (v0[:, 1] * heading).sum(-1).clamp(min=0)
    torch.testing.assert_close(pred.means[:, 0, 1, -1], heading * (along * 6.0)[:, None], atol=1e-4, rtol=0)


def test_kinematic_covariances_are_along_and_across_the_direction_of_travel() -> None:
    net = _build()
    phi = torch.tensor([0.3, 2.0, -2.5])  # three agents driving straight in three directions
    v_now = 6.0 * torch.stack([phi.cos(), phi.sin()], -1)[None]  # [1, 3, 2]
    ctrl = torch.zeros(1, 1, 3, net.config.control_degree + 1, 5)
    ctrl[..., 2], ctrl[..., 3] = 3.0, -3.0  # long along-track sigma, short cross-track sigma, rho = 0
    means, covs = net._decode_kinematic(ctrl, v_now, v_now / 6.0, torch.zeros(1, 3, dtype=torch.long))
    torch.testing.assert_close(means[0, 0, :, -1], v_now[0] * 6.0, atol=1e-3, rtol=0)  # constant velocity
    eigval, eigvec = torch.linalg.eigh(covs[0, 0, :, -1].double())
    major = eigvec[..., :, -1]  # [3, 2] eigenvector of the largest eigenvalue
    assert torch.allclose((major * v_now[0].double() / 6.0).sum(-1).abs(), torch.ones(3, dtype=torch.float64), atol=1e-6)
    assert (eigval[:, -1] / eigval[:, 0] > 100).all()


def test_kinematic_decoder_keeps_float32_under_autocast() -> None:
    net = _build()
    torch.manual_seed(1)
    ctrl = torch.randn(1, 2, 3, net.config.control_degree + 1, 5)
    v_now, heading = torch.randn(1, 3, 2) * 5, torch.tensor([[[1.0, 0.0]] * 3])
    types = torch.zeros(1, 3, dtype=torch.long)
    ref = net._decode_kinematic(ctrl, v_now, heading, types)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = net._decode_kinematic(ctrl, v_now, heading, types)
    assert out[0].dtype == torch.float32 and out[1].dtype == torch.float32
    torch.testing.assert_close(out[0], ref[0])
    torch.testing.assert_close(out[1], ref[1])


def test_inference_decode_in_chunks_equals_one_pass(monkeypatch) -> None:
    """Without autograd the decoder works a few scenes at a time; every scene's result is the one-pass one
    (to float rounding: vectorised reductions may group a longer tensor's sums differently)."""
    import mind.model.network as network

    net = _build().eval()
    torch.manual_seed(2)
    b = 5
    ctrl = torch.randn(b, net.config.num_modes, 3, net.config.control_degree + 1, 5)
    v_now, heading = torch.randn(b, 3, 2) * 5, torch.nn.functional.normalize(torch.randn(b, 3, 2), dim=-1)
    types = torch.randint(0, 3, (b, 3))
    ref = net._decode_kinematic_block(ctrl, v_now, heading, types, net.config.num_future_steps)
    per_scene = net.config.num_modes * 3 * net.config.num_future_steps
    monkeypatch.setattr(network, "DECODE_CHUNK_VALUES", 2 * per_scene)  # chunks of 2, 2 and 1 scenes
    with torch.no_grad():
        out = net._decode_kinematic(ctrl, v_now, heading, types)
    torch.testing.assert_close(out[0], ref[0], atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(out[1], ref[1], atol=1e-5, rtol=1e-6)
    x = make_scene_inputs(batch=3, agents=4, lanes=5, seed=4)
    with torch.no_grad():
        whole = net(x)
        monkeypatch.setattr(network, "DECODE_CHUNK_VALUES", 1)
        chunked = net(x)
    torch.testing.assert_close(chunked.means, whole.means, atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(chunked.covs, whole.covs, atol=1e-5, rtol=1e-6)


@pytest.mark.parametrize("trajectory", ["kinematic", "actions"])
def test_num_steps_gives_the_first_steps_of_the_whole_horizon(trajectory) -> None:
    net = _build(trajectory=trajectory)
    x = make_scene_inputs(batch=2, agents=4, lanes=5, seed=6)
    with torch.no_grad():
        whole = net(x)
        part = net(x, num_steps=17)
    assert part.means.shape[3] == 17 and part.covs.shape[3] == 17
    torch.testing.assert_close(part.means, whole.means[:, :, :, :17], atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(part.covs, whole.covs[:, :, :, :17], atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(part.logits, whole.logits, atol=0, rtol=0)
    for bad in (0, net.config.num_future_steps + 1):
        with pytest.raises(ValueError, match="num_steps"):
            net(x, num_steps=bad)


def test_checkpoints_written_before_the_trajectory_choice_load_with_the_action_decoder(tmp_path) -> None:
    from mind.model.lit_module import load_predictor

    cfg = tiny_net(trajectory="actions")
    net = ScenePredictor(NetworkConfig(**{k: v for k, v in cfg["config"].items() if k != "_target_"}))
    stored = {**cfg, "config": {k: v for k, v in cfg["config"].items() if k != "trajectory"}}
    path = tmp_path / "old.ckpt"
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                "hyper_parameters": {"net": stored}}, path)
    loaded = load_predictor(path)
    assert loaded.config.trajectory == "actions"
    x = make_scene_inputs(batch=1, agents=4, lanes=4, seed=11)
    with torch.no_grad():
        torch.testing.assert_close(loaded(x).means, net.eval()(x).means)


def test_network_config_errors_name_the_key() -> None:
    with pytest.raises(ValueError, match="'d_model'"):
        NetworkConfig(d_model=30, num_heads=4)
    with pytest.raises(ValueError, match="'num_neighbors'"):
        NetworkConfig(num_neighbors=-1)
    with pytest.raises(ValueError, match="'history_steps'"):
        NetworkConfig(history_steps=-2)
    with pytest.raises(ValueError, match="'trajectory'"):
        NetworkConfig(trajectory="bezier")
    with pytest.raises(ValueError, match="'control_degree'"):
        NetworkConfig(control_degree=60)
    with pytest.raises(ValueError, match="plausibility limit"):
        NetworkConfig(max_accel_mps2=8.0)  # a turning step would read above 8 m/s^2
    NetworkConfig(max_accel_mps2=8.0, trajectory="actions")  # the bound is the kinematic decoder's
    with pytest.raises(ValueError, match="unknown model config keys"):
        ScenePredictor({"d_modell": 64})


def test_constant_velocity_baseline_extrapolates_straight_motion() -> None:
    x = make_scene_inputs(batch=1, agents=3, lanes=2, seed=8, padding=False)
    hist = x.agent_hist.clone()
    hist[0, 0, -1, 4:6] = torch.tensor([10.0, 0.0])
    hist[0, 1, -1, 4:6] = torch.tensor([3.0, -4.0])
    hist[0, 2, -1, 6] = 0.0  # not observed now: stands still
    pred = ConstantVelocityPredictor(ConstantVelocityConfig(speed_factors=(1.0, 0.5)))(x.replace(agent_hist=hist))
    t = torch.arange(1, 61) * DT_S
    torch.testing.assert_close(pred.means[0, 0, 0, :, 0], 10.0 * t)
    torch.testing.assert_close(pred.means[0, 1, 1, :, 1], -0.5 * 4.0 * t)
    assert pred.means[0, :, 2].abs().max() == 0
    assert torch.linalg.eigvalsh(pred.covs).min() > 0 and pred.probs.shape == (1, 2)


def _plain_lanes(net: ScenePredictor, x) -> torch.Tensor:
    """The lane tokens encoded scene by scene (no sharing across the batch)."""
    return torch.cat([net.lane_encoder(x.lane_points[i : i + 1] * net.lane_scale, attrs=x.lane_attr[i : i + 1])
                      for i in range(x.batch_size)])


def test_a_shared_map_is_encoded_once_and_equals_the_per_scene_encoding() -> None:
    """Scenes sharing their map tokens (AIME's pseudo-observations): each distinct lane token is
    encoded once; the tokens, and the whole prediction, equal the per-scene computation."""
    net = _build(num_neighbors=5)
    one = make_scene_inputs(batch=1, agents=6, lanes=8, seed=6, padding=False)
    other = make_scene_inputs(batch=4, agents=6, lanes=8, seed=7, padding=False)
    # four scenes with one scene's map (lane tokens and lane-lane poses) and other agents
    # each scene its own order of the tokens (AIME orders them by distance to each pseudo-ego)
    order = torch.stack([torch.randperm(8, generator=torch.Generator().manual_seed(i)) for i in range(4)])
    rep = lambda t: torch.stack([t[0, order[i]] for i in range(4)])  # noqa: E731
    shared = other.replace(lane_points=rep(one.lane_points), lane_attr=rep(one.lane_attr), lane_pose=rep(one.lane_pose))
    shared = shared.replace(rpe=relative_pose_encoding(torch.cat([shared.agent_pose, shared.lane_pose], 1),
                                                       torch.cat([shared.agent_mask, shared.lane_mask], 1)))
    calls: list[int] = []
    hook = net.lane_encoder.register_forward_hook(lambda m, args, out: calls.append(out.reshape(-1, out.shape[-1]).shape[0]))
    with torch.no_grad():
        tokens = net.encode_lanes(shared.lane_points, shared.lane_attr)
        assert calls == [8]  # 8 distinct tokens for 4 x 8
        hook.remove()
        torch.testing.assert_close(tokens, _plain_lanes(net, shared), atol=1e-6, rtol=0)
        batched = net(shared)
        singles = [net(shared.index(slice(i, i + 1))) for i in range(4)]
    # float32 over a horizon of tens of metres: a few units in the last place apart (rtol 1e-6), as kernels
    # that block a batch of four differently from a batch of one round differently on some CPUs
    torch.testing.assert_close(batched.means, torch.cat([s.means for s in singles]), atol=1e-5, rtol=1e-6)
    torch.testing.assert_close(batched.logits, torch.cat([s.logits for s in singles]), atol=1e-5, rtol=0)
    # distinct maps: the plain path, the same tokens
    with torch.no_grad():
        torch.testing.assert_close(net.encode_lanes(other.lane_points, other.lane_attr), _plain_lanes(net, other),
                                   atol=1e-6, rtol=0)


def test_shared_map_tokens_get_the_gradient_of_every_scene() -> None:
    """Training through the shared encoding: the encoder's gradient equals the per-scene one."""
    net = _build(num_neighbors=5).train()
    one = make_scene_inputs(batch=1, agents=6, lanes=8, seed=6, padding=False)
    pts, attr = one.lane_points.expand(3, -1, -1, -1).clone(), one.lane_attr.expand(3, -1, -1).clone()
    weights = torch.arange(1.0, 4.0)[:, None, None]
    grads = []
    for encode in (lambda: net.encode_lanes(pts, attr), lambda: _plain_lanes(net, one.replace(lane_points=pts, lane_attr=attr))):
        net.zero_grad()
        (encode() * weights).sum().backward()
        grads.append([p.grad.clone() for p in net.lane_encoder.parameters()])
    for a, b in zip(*grads):
        torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("neighbors", [None, 3])
def test_fusion_updates_only_the_tokens_asked_for_with_every_token_a_key(neighbors) -> None:
    """``num_outputs=Q``: the first ``Q`` tokens and their gradients equal the full stack's (three layers: the
    middle one updates only the query tokens' edges, the last only their nodes)."""
    from mind.model.layers import FusionTransformer, nearest_neighbors

    torch.manual_seed(0)
    fusion = FusionTransformer(16, 8, 2, 3, 32, 0.0)
    b, n, q = 2, 9, 4
    node = torch.randn(b, n, 16, requires_grad=True)
    key_mask = torch.ones(b, n, dtype=torch.bool)
    key_mask[1, -2:] = False
    idx = None if neighbors is None else nearest_neighbors(torch.rand(b, n, n), key_mask, neighbors)
    edge = torch.randn(b, n, n if idx is None else neighbors, 8)
    full = fusion(node, edge, key_mask, idx)[:, :q]
    (grad_full,) = torch.autograd.grad(full.square().sum(), node)
    part = fusion(node, edge, key_mask, idx, num_outputs=q)
    (grad_part,) = torch.autograd.grad(part.square().sum(), node)
    assert part.shape == (b, q, 16)
    torch.testing.assert_close(part, full, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(grad_part, grad_full, atol=1e-5, rtol=1e-5)
    assert grad_part[:, q:].abs().sum() > 0  # the other tokens still count, as keys


def test_neighbour_gathers_equal_the_elementwise_gather_with_gradients() -> None:
    """The row-copy gathers of the fusion (features of each token's neighbours, and pair features along
    the key axis) give the values and gradients of ``torch.gather`` with an expanded index."""
    from mind.model.layers import gather_neighbors, gather_pairs

    torch.manual_seed(3)
    b, n, m, d = 3, 7, 4, 5
    neighbors = torch.randint(0, n, (b, n, m))
    x = torch.randn(b, n, d, requires_grad=True)
    ref = x.gather(1, neighbors.reshape(b, n * m, 1).expand(b, n * m, d)).view(b, n, m, d)
    got = gather_neighbors(x, neighbors)
    assert torch.equal(got, ref)
    w = torch.randn_like(ref)
    (g_ref,) = torch.autograd.grad((ref * w).sum(), x)
    (g_got,) = torch.autograd.grad((got * w).sum(), x)
    torch.testing.assert_close(g_got, g_ref)
    mask = torch.rand(b, n) > 0.3
    assert torch.equal(gather_neighbors(mask, neighbors), mask.gather(1, neighbors.reshape(b, n * m)).view(b, n, m))
    pairs = torch.randn(b, n, n, 2)
    assert torch.equal(gather_pairs(pairs, neighbors), pairs.gather(2, neighbors[..., None].expand(-1, -1, -1, 2)))
