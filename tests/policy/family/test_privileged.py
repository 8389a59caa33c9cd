"""The privileged auxiliary target (policy.family.privileged): what it reads from the pose record, and how it trains."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from policy.family import config as PC
from policy.family.privileged import PrivilegedStateError, privileged_targets
from policy.pretrain.data import StreamMismatchError
from tacsim.scene_record import SceneLayout
from tests.policy.family.corpora import factory, feature_cache, smoke_train, syn, wrist_config  # noqa: F401


def _state(layout, poses: dict, visible=()) -> np.ndarray:
    s = np.zeros(layout.width, np.float32)
    for i, e in enumerate(layout.entities):
        p, q = poses.get(e, ((0, 0, 0), (1, 0, 0, 0)))
        s[i * 7:i * 7 + 7] = [*p, *q]
    at = len(layout.entities) * 7
    for i, e in enumerate(layout.entities[:layout.drawing]):
        s[at + i] = 1.0 if (not e.startswith("hole_board") or e in visible) else 0.0
    return s


def test_positions_are_in_the_base_frame_relative_to_the_tcp_and_follow_the_visible_clearance_copy():
    lay = SceneLayout(("robot/-1", "hole_board/-1", "hole_board_clearance_0.30mm/-1", "peg/-1", "camera/wrist"),
                      ("wrist",), ())
    yaw = Rotation.from_euler("z", 90, degrees=True)
    qw = yaw.as_quat()[[3, 0, 1, 2]]
    base = ((1.0, 0.0, 0.0), qw)
    poses = {"robot/-1": base, "hole_board/-1": ((1.0, 0.5, 0.1), (1, 0, 0, 0)),
             "hole_board_clearance_0.30mm/-1": ((1.0, 0.2, 0.1), (1, 0, 0, 0)), "peg/-1": ((1.0, 0.3, 0.2), (1, 0, 0, 0))}
    s = np.stack([_state(lay, poses, visible=("hole_board/-1",)), _state(lay, poses, visible=("hole_board_clearance_0.30mm/-1",))])
    tcp = np.array([[0.3, 0.0, 0.25], [0.3, 0.0, 0.25]])
    p = privileged_targets(lay, s, tcp, ("hole_board", "peg"))
    # World (1, 0.5, 0.1) is (0.5, 0, 0.1) in a base at (1, 0, 0) turned 90 degrees about z.
    np.testing.assert_allclose(p[0, :3], [0.5 - 0.3, 0.0, 0.1 - 0.25], atol=1e-6)
    np.testing.assert_allclose(p[1, :3], [0.2 - 0.3, 0.0, 0.1 - 0.25], atol=1e-6)  # the active copy
    np.testing.assert_allclose(p[:, 3:], [[0.0, 0.0, -0.05]] * 2, atol=1e-6)
    with pytest.raises(PrivilegedStateError, match="no entity 'socket'"):
        privileged_targets(lay, s, tcp, ("socket", "peg"))


def test_recorded_episode_holds_a_fixed_fixture_and_a_part_that_moves_with_the_hand(factory):
    """On a real corpus: the fixture is bolted down, so its position relative to the TCP plus the TCP is constant; the
    peg is held from the first frame (PegInHole starts in the hand), so it stays within a few mm of the TCP while
    the hand travels centimetres."""
    from randomization.dataset.reader import DatasetReader
    from tasks.peg_in_hole import PegInHole

    root, _, _ = factory
    r = DatasetReader(root)
    e = next(e for e in r.episodes if r.episode_meta(e)["draw"]["task"] == "tacsim/PegInHole-v0")
    track = r.pose_track(e)
    tcp = np.asarray(r.episode(e)["observation.state"], np.float64).reshape(len(track), -1)[:, :3]
    p = privileged_targets(track.layout, track.states, tcp, PegInHole.scene_objects)
    assert np.ptp(tcp, axis=0).max() > 0.02  # the hand moves
    np.testing.assert_allclose(p[:, :3] + tcp, np.broadcast_to(p[0, :3] + tcp[0], (len(p), 3)), atol=2e-5)
    part = p[:, 3:]
    assert np.abs(part - part[0]).max() < 0.004


def test_auxiliary_head_trains_the_resnet_and_reports_its_error_in_mm(factory, tmp_path):
    from policy.family.trainer import train_policy

    root, _, _ = factory
    cfg = PC.replace(PC.method_config("vla", "smoke", "target-tcp"), privileged_weight=1.0)
    out = tmp_path / "p.pt"
    m = train_policy(root, out, "vla", "smoke", progress=False, model_cfg=cfg, train_cfg=smoke_train(4))
    assert set(m["val_privileged_rms_mm"]) == {"fixture", "part"}
    assert all(np.isfinite(v) and v > 0 for v in m["val_privileged_rms_mm"].values())
    logs = [json.loads(x) for x in (tmp_path / "p.pt.metrics.jsonl").read_text().splitlines()]
    train = [x for x in logs if x["event"] == "train"]
    assert all({"action_loss", "privileged_loss"} <= set(x) for x in train)
    np.testing.assert_allclose(train[-1]["loss"], train[-1]["action_loss"] + train[-1]["privileged_loss"], rtol=1e-5)

    # The auxiliary loss alone reaches the image trunk (it shapes what the cameras' features hold).
    from policy.family.data import PolicyData
    from policy.family.model import build_model

    pdata = PolicyData(root, cfg, use_cache=False)
    model = build_model(cfg, None, None, len(pdata.stats_tasks) + 1)
    model.set_stats(pdata.stats(np.arange(len(pdata))))
    b = pdata.batch(np.arange(4), model)
    model.zero_grad()
    model.privileged_head(model.privileged_features(b)).pow(2).mean().backward()
    assert float(next(model.obs.trunk.parameters()).grad.abs().sum()) > 0

    # The checkpoint loads for inference, head and all.
    from policy.family.runtime import load

    assert load(out).model.privileged_head is not None


def test_a_corpus_without_the_pose_record_and_a_frozen_prefix_are_refused(syn, tmp_path):
    from policy.family.trainer import train_policy

    root, _, _ = syn
    cfg = PC.replace(wrist_config("vla"), privileged_weight=0.5)
    with pytest.raises(StreamMismatchError, match="no pose record.*--privileged-weight 0"):
        train_policy(root, tmp_path / "p.pt", "vla", "smoke", progress=False, model_cfg=cfg, train_cfg=smoke_train(2))
    with pytest.raises(PC.ConfigError, match="frozen prefix"):
        PC.replace(cfg, prefix="frozen")
    with pytest.raises(PC.ConfigError, match=">= 0"):
        PC.replace(cfg, privileged_weight=-1.0)
    assert PC.method_config("vla", "cpu").privileged_weight == 0.0  # off unless asked for
