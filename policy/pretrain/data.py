"""CMP training frames from a dataset in the LeRobot v3 layout (a tacsim corpus or imported real data).

Everything is decoded once and held in memory as uint8 at the network's sizes (a few hundred MB
for ~10k frames), so a batch is one indexing operation: no DataLoader workers on a 2-core machine.

Tactile normalisation is one pure function (`normalize_tactile`) applied to sim and real frames
alike: resize to the configured size (128x160), then subtract (or divide by) the episode's
no-contact background frame and scale into [-1, 1]. Subtracting the background removes what differs
most between sensors (LED colours, gel tint, illumination falloff) and keeps the contact signal.

"In contact versus free space" (the split of the CMP's claims, and the background's frames) is the
factory's `contact.environment` column: 1 while the held object or tool touches the world. The
sensor's own `contact` flag is no use for it on factory corpora: the grasped object presses on the
gel in ~99 % of frames. Corpora without the column (written before it existed) fall back to the task
phase (approach, pre-contact = free space; alignment, interaction, success = contact) with a
ContactLabelWarning that says so; data with neither (real recordings) has no split.
"""

from __future__ import annotations

from pathlib import Path

import warnings

import numpy as np
import torch
import torch.nn.functional as F

from policy.pretrain.config import CMPConfig, TactileNormConfig

TACTILE_KEY = "observation.tactile.image"
STATE_KEY = "observation.state"
PREV_ACTION_KEY = "observation.previous_action"
ENV_CONTACT_KEY = "contact.environment"
SENSOR_CONTACT_KEY = "contact"
FIRST_CONTACT_PHASE = 2  # tasks.PHASES: approach, pre-contact | alignment, interaction, success


class StreamMismatchError(ValueError):
    """A dataset lacks a stream the model needs, or a stream has the wrong shape."""


class ContactLabelWarning(UserWarning):
    """A dataset lacks `contact.environment`: contact versus free space is taken from a weaker label."""


def environment_contact(ep: dict) -> tuple[np.ndarray | None, str]:
    """An episode's contact-versus-free-space label (T,) 0/1 and where it came from.

    Returns (label, source) with source "contact.environment" (the factory's column), "phase" (the
    fallback for corpora without it: phase >= alignment counts as contact) or "none" (label None).
    """
    if ENV_CONTACT_KEY in ep:
        return np.asarray(ep[ENV_CONTACT_KEY]).reshape(-1).astype(np.int64), ENV_CONTACT_KEY
    if "phase" in ep:
        return (np.asarray(ep["phase"]).reshape(-1) >= FIRST_CONTACT_PHASE).astype(np.int64), "phase"
    return None, "none"


def resize_frames(frames: np.ndarray | torch.Tensor, height: int, width: int, chunk: int = 256) -> torch.Tensor:
    """(T, H, W, 3) uint8 -> (T, 3, height, width) uint8, bilinear with antialiasing when shrinking."""
    x = torch.as_tensor(np.asarray(frames))
    out = torch.empty((len(x), 3, height, width), dtype=torch.uint8)
    for i in range(0, len(x), chunk):
        c = x[i:i + chunk].permute(0, 3, 1, 2).float()
        if c.shape[-2:] != (height, width):
            c = F.interpolate(c, size=(height, width), mode="bilinear", align_corners=False, antialias=True)
        out[i:i + chunk] = c.round().clamp(0, 255).to(torch.uint8)
    return out


def tactile_background(frames: torch.Tensor, contact: np.ndarray | None, cfg: TactileNormConfig) -> torch.Tensor:
    """An episode's no-contact frame: the median of its contact-free frames, else of its first frames.

    Args:
        frames: (T, 3, H, W) uint8, already resized.
        contact: (T,) 0/1 (contact with the environment, see environment_contact) or None (real
            recordings without a contact label).
    """
    if contact is not None and (np.asarray(contact).reshape(-1) == 0).any():
        sel = frames[torch.as_tensor(np.asarray(contact).reshape(-1) == 0)]
    else:
        sel = frames[: cfg.background_frames]
    return sel.float().median(dim=0).values


def normalize_tactile(frames: torch.Tensor, background: torch.Tensor | None, cfg: TactileNormConfig) -> torch.Tensor:
    """uint8 (B, 3, H, W) frames (+ background (B or 1, 3, H, W)) -> float (B, 3, H, W) in [-1, 1]."""
    x = frames.float()
    if cfg.mode == "raw" or background is None:
        return x / 127.5 - 1.0
    if cfg.mode == "subtract":
        y = (x - background) / 255.0 * cfg.gain
    else:
        y = (x / background.clamp(min=1.0) - 1.0) * cfg.gain
    return y.clamp(-1.0, 1.0)


def check_streams(reader, cfg: CMPConfig, with_images: bool = True, source_hw: tuple[int, int] | None = None) -> None:
    """Raise StreamMismatchError naming every stream the CMP needs that the dataset lacks or mis-shapes.

    Args:
        source_hw: the tactile frame size (H, W) the model was trained on (fine-tuning); frames of
            another aspect ratio would be distorted differently by the resize, so they are refused.
    """
    problems = []
    feats = reader.features
    for v in cfg.views if with_images else ():
        key = f"observation.images.{v}"
        if key not in reader.video_keys:
            problems.append(f"missing camera stream {key!r}")
    if TACTILE_KEY not in reader.video_keys:
        problems.append(f"missing tactile stream {TACTILE_KEY!r}")
    else:
        h, w = feats[TACTILE_KEY]["shape"][:2]
        if source_hw is not None and abs(h / w - source_hw[0] / source_hw[1]) > 0.02:
            problems.append(f"tactile frames are {h}x{w} (HxW), aspect {h / w:.3f}; the model was trained on "
                            f"{source_hw[0]}x{source_hw[1]} frames (aspect {source_hw[0] / source_hw[1]:.3f}); "
                            "rotate or crop them to that aspect")
    if not with_images:
        pass
    elif PREV_ACTION_KEY in feats:
        shape = feats[PREV_ACTION_KEY]["shape"]
        if list(shape) != [cfg.action_dim]:
            problems.append(f"{PREV_ACTION_KEY!r} has shape {shape}, the model expects [{cfg.action_dim}]")
    elif STATE_KEY in feats:
        shape = feats[STATE_KEY]["shape"]
        if list(shape) != [cfg.action_dim]:
            problems.append(f"{STATE_KEY!r} has shape {shape}, the model expects [{cfg.action_dim}]")
    else:
        problems.append(f"neither {PREV_ACTION_KEY!r} nor {STATE_KEY!r} (to derive it from) is present")
    if problems:
        raise StreamMismatchError(f"{reader.root} does not fit this CMP: " + "; ".join(problems)
                                  + f". Streams present: {sorted(reader.features)}")


class CMPFrames:
    """All frames of a dataset, ready for the CMP.

    Attributes (all length N): images uint8 (N, V, 3, S, S), tactile uint8 (N, 3, H, W), background
    index into `backgrounds`, prev_action float (N, A), phase int (-1 if absent), contact int (1 in
    contact with the environment, 0 free space, -1 unknown; see environment_contact), sensor_contact
    int (the sensor's own flag, -1 if absent), task, episode, frame. `contact_source` names where
    `contact` came from: "contact.environment", "phase" (a ContactLabelWarning was issued) or "none".
    """

    def __init__(self, root: str | Path, cfg: CMPConfig, episodes: list[int] | None = None, with_images: bool = True,
                 source_hw: tuple[int, int] | None = None):
        from randomization.dataset.reader import DatasetReader

        self.root = Path(root)
        self.cfg = cfg
        reader = DatasetReader(root)
        if len(reader) == 0:
            raise StreamMismatchError(f"{root} holds no frames")
        check_streams(reader, cfg, with_images, source_hw)
        self.source_hw = tuple(reader.features[TACTILE_KEY]["shape"][:2])
        self.with_images = with_images
        norm = cfg.tactile.norm
        eps = sorted(reader.episodes) if episodes is None else list(episodes)
        missing = sorted(set(eps) - set(reader.episodes))
        if missing:
            have = sorted(reader.episodes)
            raise StreamMismatchError(f"{root} has no episode(s) {_span(missing)}; it holds {len(have)} episode(s), "
                                      f"{_span(have)}: pick --episodes among those")
        imgs, tact, bgs, bg_idx, prev, phase, contact, sensor, task, epi, frame = ([] for _ in range(11))
        sources = set()
        for k, e in enumerate(eps):
            ep = reader.episode(e)
            n = len(ep["frame_index"])
            if with_images:
                imgs.append(torch.stack([resize_frames(ep[f"observation.images.{v}"], cfg.image_size, cfg.image_size)
                                         for v in cfg.views], dim=1))
            else:
                imgs.append(torch.zeros((n, 0, 3, 1, 1), dtype=torch.uint8))
            t = resize_frames(ep[TACTILE_KEY], norm.height, norm.width)
            c, src = environment_contact(ep)
            sources.add(src)
            tact.append(t)
            bgs.append(tactile_background(t, c, norm))
            bg_idx.append(np.full(n, k))
            if PREV_ACTION_KEY in ep:
                pa = ep[PREV_ACTION_KEY].reshape(n, -1)
            elif not with_images and STATE_KEY not in ep:
                pa = np.zeros((n, cfg.action_dim))
            else:  # the authors' definition: state_t - state_{t-1}
                st = ep[STATE_KEY].reshape(n, -1)
                pa = np.diff(st, axis=0, prepend=st[:1])
            prev.append(pa.astype(np.float32))
            phase.append(ep["phase"].reshape(-1) if "phase" in ep else np.full(n, -1))
            contact.append(c if c is not None else np.full(n, -1))
            sensor.append(ep[SENSOR_CONTACT_KEY].reshape(-1) if SENSOR_CONTACT_KEY in ep else np.full(n, -1))
            task.append(ep["task_index"].reshape(-1))
            epi.append(np.full(n, e))
            frame.append(ep["frame_index"].reshape(-1))
        self.images = torch.cat(imgs)
        self.tactile = torch.cat(tact)
        self.backgrounds = torch.stack(bgs)
        self.background_index = torch.as_tensor(np.concatenate(bg_idx))
        self.prev_action = torch.as_tensor(np.concatenate(prev))
        self.phase = np.concatenate(phase).astype(np.int64)
        self.contact = np.concatenate(contact).astype(np.int64)
        self.sensor_contact = np.concatenate(sensor).astype(np.int64)
        self.contact_source = "+".join(sorted(sources))
        if "phase" in sources:
            warnings.warn(f"{self.root} has no {ENV_CONTACT_KEY!r} column (a corpus from before the factory "
                          "recorded it): contact versus free space is taken from the task phase (alignment, "
                          "interaction, success = contact). Regenerate the corpus for the measured label.",
                          ContactLabelWarning, stacklevel=2)
        self.task = np.concatenate(task).astype(np.int64)
        self.episode = np.concatenate(epi).astype(np.int64)
        self.frame = np.concatenate(frame).astype(np.int64)
        self.tasks = _task_names(reader)

    def __len__(self) -> int:
        return len(self.tactile)

    def batch(self, idx) -> dict:
        """Tensors for frames `idx`: images float [0, 1], prev_action, tactile normalised to [-1, 1]."""
        idx = torch.as_tensor(idx, dtype=torch.long)
        bg = self.backgrounds[self.background_index[idx]]
        return {"images": self.images[idx].float() / 255.0, "prev_action": self.prev_action[idx],
                "tactile": normalize_tactile(self.tactile[idx], bg, self.cfg.tactile.norm)}


def _span(ids: list[int]) -> str:
    """[0, 1, 2, 5] -> '0-2, 5' (how --episodes is written)."""
    if not ids:
        return "none"
    parts, start = [], ids[0]
    for a, b in zip(ids, ids[1:] + [None]):
        if b != a + 1:
            parts.append(f"{start}-{a}" if a > start else f"{a}")
            start = b
    return ", ".join(parts)


def _task_names(reader) -> dict[int, str]:
    try:
        import pyarrow.parquet as pq

        t = pq.read_table(reader.root / "meta" / "tasks.parquet").to_pylist()
        return {int(r["task_index"]): str(r["task"]) for r in t}
    except Exception:  # tasks.parquet is optional for our purposes
        return {}


def split_episodes(episodes: np.ndarray, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices of train and validation, split by episode (no frame of a val episode is trained on)."""
    uniq = np.unique(episodes)
    rng = np.random.default_rng(seed)
    n_val = int(round(len(uniq) * val_fraction)) if len(uniq) > 1 else 0
    val_eps = set(rng.permutation(uniq)[:n_val].tolist())
    is_val = np.isin(episodes, list(val_eps))
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def corpus_sensor_model(data) -> str | None:
    """The sensor model id the factory recorded in a dataset's info.json (None: real recordings, or a
    corpus from before datasets recorded it)."""
    import json

    p = Path(data) / "meta" / "info.json"
    return (json.loads(p.read_text()).get("tacsim_sensor") or {}).get("id") if p.is_file() else None


def sensor_model_mismatch(frozen_path, frozen_model: str | None, data, data_model: str | None) -> str | None:
    """Why a frozen tactile model must not read this corpus's touch, or None. Only two known, different
    sim sensor models clash: a model pre-trained in sim reading real frames (None) is the sim-to-real
    use, and a checkpoint from before the id was recorded cannot be checked."""
    if frozen_model is None or data_model is None or frozen_model == data_model:
        return None
    return (f"{frozen_path} was trained on touch from sensor model {frozen_model} and {data} was made with "
            f"{data_model}: its tactile inputs would be out of distribution; train it on a corpus of the same "
            "sensor model (or regenerate this one)")
