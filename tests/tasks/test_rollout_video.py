"""Rollout videos go through tacsim's one pinned writer (issue 16, item 8): the same frames give the
same bytes, as the datasets' streams do."""

import numpy as np
import pytest

from tacsim.video import read_video
from tasks.rollout import _VideoWriter


def _episode(path, seed=0, steps=4):
    rng = np.random.default_rng(seed)
    w = _VideoWriter(str(path), fps=20.0)
    for t in range(steps):
        obs = {f"observation.images.{k}": rng.integers(0, 255, (64, 64, 3), np.uint8) for k in ("base", "side", "wrist")}
        obs["observation.tactile.image"] = rng.integers(0, 255, (60, 80, 3), np.uint8)
        info = {"phase": "approach", "aligned": False, "success": False, "tactile_normal_force_n": 1.0,
                "ft_force_n": 0.0}
        w.add(obs, info, 0, t)
    w.close()


def test_same_frames_same_bytes(tmp_path):
    _episode(tmp_path / "a.mp4")
    _episode(tmp_path / "b.mp4")
    assert (tmp_path / "a.mp4").read_bytes() == (tmp_path / "b.mp4").read_bytes()
    frames = read_video(tmp_path / "a.mp4")
    assert frames.shape[0] == 4 and frames.shape[1] % 2 == 0 and frames.shape[2] % 2 == 0


def test_the_pinned_writer_is_the_one_used(tmp_path, monkeypatch):
    import tacsim.video
    made = []
    real = tacsim.video.VideoWriter

    class Spy(real):
        def __init__(self, *a, **k):
            made.append(k)
            super().__init__(*a, **k)

    monkeypatch.setattr(tacsim.video, "VideoWriter", Spy)
    _episode(tmp_path / "c.mp4", steps=1)
    assert made == [{"lossless": False, "mark": True}]  # marked: a re-run may replace it (assets.outputs)


def test_rollout_and_generate_share_the_camera_size_default_and_its_floor():
    import pytest

    from policy.interface import ObsRequirements
    from randomization.factory import GenerateConfig
    from tacsim.view_cameras import DEFAULT_CAMERA_SIZE
    from tasks.env import EnvConfig
    from tasks.rollout import RolloutConfig
    assert (RolloutConfig(task="PegInHole").camera_size == GenerateConfig(tasks=("x",), episodes=1, out="o").camera_size
            == ObsRequirements().camera_size == EnvConfig().camera_height == EnvConfig().camera_width
            == DEFAULT_CAMERA_SIZE)
    with pytest.raises(ValueError, match=r"^--camera-size must be an integer in \[32, 2048\] pixels, got 16$"):
        RolloutConfig(task="PegInHole", camera_size=16, video="x.mp4")
    with pytest.raises(ValueError, match=r"^--camera-size must be an integer in \[32, 2048\] pixels, got 4096$"):
        RolloutConfig(task="PegInHole", camera_size=4096)


def test_a_video_path_holding_a_users_file_is_refused_before_any_episode(tmp_path):
    """`rollout --video` never replaces a file tacsim did not write (issue 33's shared check); a wrong suffix is
    refused too. Both before any env is built."""
    from tasks.rollout import RolloutConfig
    mine = tmp_path / "mine.mp4"
    mine.write_bytes(b"a user's video")
    with pytest.raises(ValueError, match="tacsim did not write it"):
        RolloutConfig(task="PegInHole", video=str(mine))
    assert mine.read_bytes() == b"a user's video"
    with pytest.raises(ValueError, match=r"--video must end in \.mp4"):
        RolloutConfig(task="PegInHole", video=str(tmp_path / "clip.gif"))
    RolloutConfig(task="PegInHole", video=str(tmp_path / "new.mp4"))  # a new file is fine
