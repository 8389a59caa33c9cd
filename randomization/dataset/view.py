"""`tacsim dataset view`: one episode's streams side by side (MP4) or as a contact sheet (PNG)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from randomization.dataset.reader import DatasetReader
from randomization.dataset.video import VideoWriter
from tasks.base import PHASES


def _tiles(ep: dict, t: int, keys: list[str], height: int) -> np.ndarray:
    tiles = []
    for k in keys:
        img = ep[k][t]
        w = int(round(img.shape[1] * height / img.shape[0]))
        tiles.append(cv2.resize(img, (w, height), interpolation=cv2.INTER_NEAREST))
    row = np.concatenate(tiles, axis=1)
    label = f"t={t}"
    if "phase" in ep:
        label += f"  {PHASES[int(np.ravel(ep['phase'][t])[0])]}"
    if "observation.tactile.normal_force" in ep:
        label += f"  F={float(np.ravel(ep['observation.tactile.normal_force'][t])[0]):.2f} N"
    cv2.putText(row, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return row


def view_episode(root: str | Path, episode: int, out: str | Path, height: int = 160) -> Path:
    """Write episode `episode` of dataset `root` to `out`: an MP4 of every frame or a PNG contact sheet of six.

    Raises:
        ValueError: `out` is not .mp4/.png, is a folder or a file tacsim did not write, or the episode is
            not in the dataset.
    """
    from assets.outputs import check_out_file, write_png
    out = check_out_file(out, (".mp4", ".png"))
    r = DatasetReader(root)
    if episode not in r.episodes:
        raise ValueError(f"episode {episode} is not in {root}; it has {sorted(r.episodes)[:10]}...")
    ep = r.episode(episode)
    keys = [k for k in r.video_keys]
    out.parent.mkdir(parents=True, exist_ok=True)
    n = len(ep["frame_index"])
    if out.suffix.lower() == ".mp4":
        first = _tiles(ep, 0, keys, height)
        h, w = first.shape[:2]
        vw = VideoWriter(out, r.fps, h - h % 2, w - w % 2, lossless=False, mark=True)
        for t in range(n):
            vw.add(_tiles(ep, t, keys, height)[: h - h % 2, : w - w % 2])
        vw.close()
    else:
        picks = np.linspace(0, n - 1, min(n, 6)).astype(int)
        write_png(out, np.concatenate([_tiles(ep, t, keys, height) for t in picks], axis=0))
    return out
