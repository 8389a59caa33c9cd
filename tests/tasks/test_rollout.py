"""`tacsim rollout`: episodes, the MP4 with the three cameras and the tactile image, and the JSON line."""

import json

import numpy as np

from randomization.dataset.video import read_video
from tacsim.cli.main import main


def test_rollout_writes_the_video_and_ends_with_the_summary(tmp_path, capsys):
    video = tmp_path / "peg.mp4"
    assert main(["rollout", "--task", "PegInHole", "--expert", "--episodes", "1", "--seed", "1000",
                 "--video", str(video), "--camera-size", "32", "--tactile-scale", "0.25"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    summary = json.loads(out[-1])
    assert summary["task"] == "tacsim/PegInHole-v0" and summary["episodes"] == 1
    assert summary["success_rate"] == 1.0 and summary["alignment_rate"] == 1.0  # seed 1000: 50/50 in the bench
    assert any("success" in line for line in out[:-1])  # the table comes before the JSON line
    frames = read_video(video)
    steps = summary["mean_steps"]
    assert len(frames) == steps + 1  # the reset frame, then one per control step
    # A 36 px overlay bar over 256 px tiles: base | side | wrist | tactile (320 x 240 scaled to 256 high).
    assert frames.shape[1:] == (292, 3 * 256 + 340, 3)
    bar, tiles = frames[:, :36].astype(int), frames[:, 36:].astype(int)
    assert bar.max() > 200 and np.median(bar) < 10  # white text on black
    tactile = tiles[:, :, 3 * 256:]
    assert tactile.std() > 5 and not np.array_equal(tactile[0], tactile[-1])  # the touch changes over the episode
