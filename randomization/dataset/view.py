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
    return _label(row, label)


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


TOUCH_IMAGE = "observation.tactile.image"
FORCE_KEY = "observation.tactile.normal_force"


def _fit(img: np.ndarray, height: int) -> np.ndarray:
    w = int(round(img.shape[1] * height / img.shape[0]))
    return cv2.resize(np.ascontiguousarray(img), (w, height), interpolation=cv2.INTER_AREA)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    img = img.copy()
    cv2.putText(img, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def compare_touch(after: str | Path, episode: int, out: str | Path, before: str | Path | None = None,
                  real: str | Path | None = None, frames: int = 4, height: int = 160) -> Path:
    """A PNG of a re-touched episode beside its source: per row, a real press (`real`: a press folder, as
    `tacsim sensor calibrate --frames` reads), the source's touch image (before) and the re-touched one (after),
    at the `frames` frames of the episode that press hardest (normal force; at least a third of an even
    spacing apart), evenly spaced without a force stream.

    `before` defaults to the corpus `after` was re-touched from (meta/info.json `retouched_from`). The real
    presses are the folder's first `frames` images by name: they show the sensor's look, not the same contact.

    Raises:
        ValueError: `out` is not a .png or is a file tacsim did not write; no source is known or given; the
            episode is not in both corpora, or their lengths differ (not one re-touched from the other).
        FileNotFoundError: `real` is not a press folder.
    """
    from assets.outputs import check_out_file, write_png
    out = check_out_file(out, (".png",))
    ra = DatasetReader(after)
    if before is None:
        before = ra.info.get("retouched_from")
        if before is None:
            raise ValueError(f"{after} was not made by `tacsim dataset retouch` (meta/info.json has no "
                             "retouched_from): name the source with --source SRC")
    rb = DatasetReader(before)
    for r, name in ((ra, after), (rb, before)):
        if episode not in r.episodes:
            raise ValueError(f"episode {episode} is not in {name}; it has {sorted(r.episodes)[:10]}...")
        if TOUCH_IMAGE not in r.video_keys:
            raise ValueError(f"{name} has no {TOUCH_IMAGE} stream to compare")
    ea, eb = ra.episode(episode), rb.episode(episode)
    n = len(ea["frame_index"])
    if len(eb["frame_index"]) != n:
        raise ValueError(f"episode {episode} has {n} frames in {after} and {len(eb['frame_index'])} in {before}: "
                         "compare a re-touched corpus with its own source")
    if FORCE_KEY in eb:
        force = np.asarray(eb[FORCE_KEY], np.float64).reshape(n, -1)[:, 0]
        # The hardest presses, spread out: neighbours of a chosen frame look the same.
        gap, chosen = max(1, n // (3 * frames)), []
        for t in np.argsort(-force, kind="stable"):
            if len(chosen) < frames and all(abs(int(t) - c) >= gap for c in chosen):
                chosen.append(int(t))
        picks = np.sort(chosen)
    else:
        force, picks = None, np.linspace(0, n - 1, min(frames, n)).astype(int)
    presses = None
    if real is not None:
        from tacsim.gelsight.calibration import read_press_folder
        presses = read_press_folder(real)
    rows = []
    for i, t in enumerate(picks):
        f = "" if force is None else f"  {force[t]:.2f} N"
        tiles = [_label(_fit(eb[TOUCH_IMAGE][t], height), f"before t={t}{f}"),
                 _label(_fit(ea[TOUCH_IMAGE][t], height), "after")]
        if presses is not None:
            k = i % len(presses.presses)
            tiles.insert(0, _label(_fit(presses.presses[k], height), f"real {presses.names[k]}"))
        rows.append(np.concatenate(tiles, axis=1))
    out.parent.mkdir(parents=True, exist_ok=True)
    write_png(out, np.concatenate(rows, axis=0))
    return out
