"""The policy action space (policy.family.action_space): pure functions on synthetic poses, checked against the env's
own update law (PandaGelSight.apply_action / set_target on a stand-in robot); oracle replays: test_oracle.py."""

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from policy.family import action_space as A
from tacsim.robot import ControllerConfig, PandaGelSight
from tacsim.transforms import Pose

DOWN_ROTVEC = np.array([np.pi, 0.0, 0.0])  # the hand pointing at the table: a rotation vector of norm pi


def _poses(rng, n, near=None, pos_m=0.01, rot_rad=0.1):
    """n poses around `near` (default: above the table, hand down, yawed): within pos_m, rot_rad of it."""
    if near is None:
        yaw = Rotation.from_euler("z", rng.uniform(-0.5, 0.5, (n, 1)))
        base = np.concatenate([rng.uniform([0.4, -0.1, 0.05], [0.6, 0.1, 0.2], (n, 3)),
                               (yaw * Rotation.from_rotvec(DOWN_ROTVEC)).as_rotvec()], axis=1)
        return base
    d = rng.normal(size=(n, 3))
    d *= (rng.uniform(0, pos_m, n) / np.linalg.norm(d, axis=1))[:, None]
    w = rng.normal(size=(n, 3))
    w *= (rng.uniform(0, rot_rad, n) / np.linalg.norm(w, axis=1))[:, None]
    rot = (Rotation.from_rotvec(w) * Rotation.from_rotvec(near[:, 3:])).as_rotvec()
    return np.concatenate([near[:, :3] + d, rot], axis=1)


def _pose(v) -> Pose:
    return Pose.from_rotation(v[:3], Rotation.from_rotvec(v[3:6]))


def _env_update(current_target, tcp, action):
    """The controller target after the env applies `action`: the robot's own apply_action and set_target."""
    fake = SimpleNamespace(config=ControllerConfig(), target=_pose(current_target), tcp_pose=lambda: _pose(tcp),
                           set_gripper=lambda cmd: None)
    fake.set_target = lambda pose: PandaGelSight.set_target(fake, pose)
    PandaGelSight.apply_action(fake, action)
    return A.pose_vector(fake.target)


def _close(a, b, tol):
    """Position and rotation of two (..., 6) poses agree to tol (m, rad)."""
    d = A.relative_pose(a, b)
    assert np.abs(d[..., :3]).max() < tol and np.linalg.norm(d[..., 3:], axis=-1).max() < tol


def test_config_reads_the_controller_and_checks_its_fields():
    c = A.ActionSpaceConfig()
    assert (c.max_delta_pos_m, c.max_delta_rot_rad) == (ControllerConfig().max_delta_pos_m,
                                                       ControllerConfig().max_delta_rot_rad)
    assert A.ActionSpaceConfig.for_controller(ControllerConfig(max_delta_pos_m=0.01)).max_delta_pos_m == 0.01
    for bad in ({"frame": "world"}, {"gripper_open_above": 0.2, "gripper_close_below": 0.6},
                {"max_delta_pos_m": 0.0}):
        with pytest.raises(ValueError):
            A.ActionSpaceConfig(**bad)


@pytest.mark.parametrize("frame", A.FRAMES)
def test_recorded_target_comes_back_through_the_env(frame):
    """Recorded (tcp, next target) -> policy target -> desired target -> env action -> the env's own update
    reproduces the recorded next target (unclipped steps)."""
    rng = np.random.default_rng(0)
    n = 64
    tcp = _poses(rng, n)
    current = _poses(rng, n, tcp, 0.008, 0.1)       # the target before the action (a preload)
    recorded = _poses(rng, n, current, 0.015, 0.12)  # after it: within one action's reach
    cmd = rng.choice([-1.0, 1.0], n)
    labels = A.policy_targets(tcp, recorded, cmd, frame)
    assert labels.shape == (n, A.POSE_DIMS[frame] + 1)
    desired = A.target_pose(tcp, labels, frame)
    actions = A.env_action(desired, current, labels[:, -1])
    assert np.abs(actions[:, :6]).max() <= 1.0
    np.testing.assert_array_equal(actions[:, 6], cmd)
    after = np.array([_env_update(current[i], tcp[i], actions[i]) for i in range(n)])
    _close(after, recorded, 1e-6)


def test_env_action_clips_like_the_expert():
    cur = np.array([0.5, 0.0, 0.1, *DOWN_ROTVEC])
    far = A.compose_pose(cur, [0.06, -0.08, 0.0, 0.0, 0.0, 0.6])
    a = A.env_action(far, cur, 0)
    assert np.linalg.norm(a[:3]) == pytest.approx(1.0) and np.linalg.norm(a[3:6]) == pytest.approx(1.0)
    np.testing.assert_allclose(a[:3], np.array([0.6, -0.8, 0.0]), atol=1e-12)  # direction kept
    np.testing.assert_allclose(a[3:6], [0.0, 0.0, 1.0], atol=1e-12)
    assert a[6] == -1.0
    # Batched: (N, 6) desired against one current target.
    b = A.env_action(np.stack([far, cur]), cur, np.array([1, 0]))
    assert b.shape == (2, 7) and np.allclose(b[1, :6], 0.0) and list(b[:, 6]) == [1.0, -1.0]


def test_tcp_and_base_frames_agree_and_chunks_use_the_query_tcp():
    rng = np.random.default_rng(1)
    T, H = 30, 16
    tcp = _poses(rng, T)
    target = _poses(rng, T, tcp, 0.01, 0.05)
    cmd = np.where(np.arange(T) < 20, -1.0, 1.0)
    for frame in A.FRAMES:
        _close(A.target_pose(tcp, A.policy_targets(tcp, target, cmd, frame), frame), target, 1e-12)
    q = np.array([0, 8, 24])
    chunks = {f: A.chunk_targets(tcp, target, cmd, q, H, f) for f in A.FRAMES}
    assert chunks["tcp"].shape == (3, H, 7) and chunks["base"].shape == (3, H, A.ACTION_DIM)
    idx, pad = A.chunk_indices(T, q, H)
    assert pad[2].sum() == 24 + H - T and (idx[2, pad[2]] == T - 1).all()  # the last frame repeated
    # Every entry of a chunk is relative to the TCP at its query step, not at its own step.
    np.testing.assert_allclose(chunks["tcp"][1, 5, :6], A.relative_pose(tcp[8], target[13]), atol=1e-12)
    _close(A.target_pose(tcp[q][:, None], chunks["tcp"], "tcp"), A.from_policy_pose(chunks["base"][..., :-1]), 1e-12)
    np.testing.assert_array_equal(chunks["tcp"][..., -1], chunks["base"][..., -1])
    assert set(np.unique(chunks["tcp"][..., -1])) == {0.0, 1.0}


def test_base_frame_rotation_is_continuous_where_rotation_vectors_jump():
    """About the down-pointing hand (angle pi) the absolute rotation vector jumps sign between neighbouring poses,
    and a rotation vector taken from the hand-down pose still wraps at +-pi of yaw (LightbulbScrewing's turns,
    PegTransfer's draws); frame "base"'s 6-D rotation moves by about the angle turned across both."""
    tcp = np.array([[0.5, 0.0, 0.1, *DOWN_ROTVEC]] * 2)
    wobble = Rotation.from_rotvec([[0.01, 0.0, 0.0], [-0.01, 0.0, 0.0]]) * Rotation.from_rotvec(DOWN_ROTVEC)
    target = np.concatenate([tcp[:, :3], wobble.as_rotvec()], axis=1)
    assert np.linalg.norm(target[0, 3:6] - target[1, 3:6]) > 6.0  # the raw rotation vectors
    out = A.policy_targets(tcp, target, -1.0, "base")
    assert np.linalg.norm(out[0, 3:9] - out[1, 3:9]) < 0.03
    np.testing.assert_allclose(A.policy_targets(tcp, target, -1.0, "tcp")[:, 3:6], [[0.01, 0, 0], [-0.01, 0, 0]],
                               atol=1e-12)
    yaw = Rotation.from_euler("z", [[np.pi - 0.01], [-np.pi + 0.01]]) * Rotation.from_rotvec(DOWN_ROTVEC)
    across = np.concatenate([tcp[:, :3], yaw.as_rotvec()], axis=1)
    from_down = (yaw * Rotation.from_rotvec(DOWN_ROTVEC).inv()).as_rotvec()
    assert np.linalg.norm(from_down[0] - from_down[1]) > 6.0  # the wrap a rotation from DOWN has
    six = A.to_policy_pose(across)[:, 3:9]
    assert np.linalg.norm(six[0] - six[1]) < 0.03
    for poses in (target, across):
        np.testing.assert_allclose(A.from_policy_pose(A.to_policy_pose(poses)), poses, atol=1e-12)


def test_any_six_numbers_are_a_rotation():
    """A network's 6-D output is never exactly orthonormal: from_policy_pose orthonormalises it, and a small error
    in the numbers is a small rotation."""
    rng = np.random.default_rng(4)
    poses = _poses(rng, 32)
    p = A.to_policy_pose(poses)
    noisy = p + np.concatenate([np.zeros((32, 3)), 0.01 * rng.standard_normal((32, 6))], axis=1)
    back = A.from_policy_pose(noisy)
    d = A.relative_pose(poses, back)
    assert np.linalg.norm(d[:, 3:], axis=1).max() < 0.05 and np.abs(d[:, :3]).max() == 0.0
    scaled = p.copy()
    scaled[:, 3:6] *= 3.0  # a column of the wrong length is still the same direction
    _close(A.from_policy_pose(scaled), poses, 1e-12)


def test_policy_state_holds_the_preload_and_frame_labels_the_next_target():
    rng = np.random.default_rng(3)
    T = 12
    tcp = _poses(rng, T)
    ctrl = _poses(rng, T, tcp, 0.004, 0.02)
    state = np.concatenate([tcp, rng.uniform(0, 0.08, (T, 1))], axis=1)
    s = A.policy_state(state, ctrl)
    assert s.shape == (T, A.STATE_DIM)
    np.testing.assert_allclose(s[:, :3], tcp[:, :3])
    np.testing.assert_allclose(s[:, 9], state[:, 6])
    np.testing.assert_allclose(s[:, 10:], A.preload(tcp, ctrl), atol=1e-12)
    _close(A.from_policy_pose(s[:, :9]), tcp, 1e-12)
    action = np.zeros((T, 7))
    action[:, 6] = np.where(np.arange(T) < 5, 1.0, -1.0)
    lab = A.frame_labels(ctrl, action)
    assert lab.shape == (T, A.ACTION_DIM)
    _close(A.from_policy_pose(lab[:-1, :-1]), ctrl[1:], 1e-12)  # frame t's action leaves frame t + 1's target
    _close(A.from_policy_pose(lab[-1:, :-1]), ctrl[-1:], 1e-12)  # the last frame holds still
    np.testing.assert_array_equal(lab[:, -1], (np.arange(T) < 5).astype(float))


def test_preload_sign_and_units():
    tcp = np.array([0.5, 0.0, 0.1, *DOWN_ROTVEC])
    target = np.array([0.5, 0.0, 0.097, *(Rotation.from_rotvec([0, 0, 0.1]) * Rotation.from_rotvec(DOWN_ROTVEC)).as_rotvec()])
    p = A.preload(tcp, target)
    np.testing.assert_allclose(p, [0.0, 0.0, -0.003, 0.0, 0.0, 0.1], atol=1e-12)  # m, rad: pressing down
    assert ControllerConfig().pos_stiffness_n_per_m * p[2] == pytest.approx(-4.5)  # N on the TCP, downward
    batch = A.preload(np.stack([tcp, tcp]), np.stack([target, tcp]))
    assert batch.shape == (2, 6) and np.allclose(batch[1], 0.0)
    np.testing.assert_allclose(A.policy_targets(tcp, target, -1.0, "tcp")[:6], p)


def test_gripper_bit_and_snap_hysteresis():
    np.testing.assert_array_equal(A.gripper_bit([-1.0, -0.2, 0.0, 0.42, 1.0]), [0, 0, 0, 1, 1])
    rng = np.random.default_rng(2)
    noisy = 0.5 + rng.normal(0, 0.08, 400)           # a sampler's output wandering about one threshold
    one_threshold = (noisy > 0.5).astype(int)
    assert np.count_nonzero(np.diff(one_threshold)) > 50
    snap = A.GripperSnap()
    bits = np.array([snap(p) for p in noisy])
    assert np.count_nonzero(np.diff(bits)) <= 2
    # A decisive change switches it, once; NaN keeps the state.
    snap.reset()
    seq = [0.05, 0.1, 0.6, 0.65, 0.8, 0.5, 0.35, float("nan"), 0.2, 0.9]
    assert [snap(p) for p in seq] == [0, 0, 0, 0, 1, 1, 1, 1, 0, 1]
    # One state per env.
    snap.reset()
    assert list(snap(np.array([0.0, 1.0]))) == [0, 1]
    assert list(snap(np.array([0.6, 0.4]))) == [0, 1]
    assert list(snap(np.array([0.9, 0.1]))) == [1, 0]


def test_normalisation_round_trip_exact_on_a_constant_dimension():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0, 0.01, (500, 6)), np.zeros((500, 1))], axis=1)  # gripper: always closed
    lo, hi = A.quantile_stats(x)
    assert lo[6] == hi[6] == 0.0
    z = A.normalize(x, lo, hi)
    np.testing.assert_array_equal(z[:, 6], -1.0)
    back = A.unnormalize(z, lo, hi)
    np.testing.assert_array_equal(back[:, 6], x[:, 6])            # exact
    inside = np.all(np.abs(z) < A.NORM_CLIP, axis=1)
    np.testing.assert_allclose(back[inside], x[inside], atol=1e-15)
    # Chunk-shaped input: stats over every leading axis.
    lo3, hi3 = A.quantile_stats(x.reshape(50, 10, 7))
    np.testing.assert_array_equal(lo3, lo)


def test_normalisation_is_the_policy_models():
    torch = pytest.importorskip("torch")
    from policy.family.model import NORM_CLIP, PolicyModel

    assert NORM_CLIP == A.NORM_CLIP
    x = np.linspace(-0.05, 0.05, 21)[:, None] * np.ones((1, 7))
    x[:, 6] = 0.0
    lo, hi = np.full(7, -0.02), np.full(7, 0.03)
    lo[6] = hi[6] = 0.0
    t = PolicyModel._norm(torch.as_tensor(x), torch.as_tensor(lo), torch.as_tensor(hi)).numpy()
    np.testing.assert_allclose(A.normalize(x, lo, hi), t, atol=1e-12)
    u = PolicyModel._unnorm(torch.as_tensor(t), torch.as_tensor(lo), torch.as_tensor(hi)).numpy()
    np.testing.assert_allclose(A.unnormalize(t, lo, hi), u, atol=1e-12)
