"""Behaviour-cloning data for the policies: every frame of a dataset in memory, action chunks by index arithmetic.

Like policy.pretrain.data.CMPFrames, everything is decoded once and kept as uint8 at the network's sizes (no
DataLoader workers on a 2-core machine); a batch is one indexing operation.

    images    (N, V, 3, S, S) uint8, the policy's views at its image size
    state     (N, S) float: action space "target": policy.family.action_space.policy_state (TCP with the
              rotation from the hand-down pose, gripper opening, preload = controller target - TCP), S = 13;
              "delta": the env's observation.state, S = 7
    action    (N, 7) float: "target": the controller target after the frame's action (frame "base") and the
              gripper bit, policy.family.action_space.frame_labels; "delta": the env action. Chunks: rows
              t..t+H-1 of the same episode, past its end the last row repeated and `action_is_pad` set
              (LeRobot's convention, as ActionChunkDataset)
    stats_row (N,) the row of the per-task normalisation stats (one per task, `stats_tasks` in row order)
    previous  row t-1 of the same episode (row t at an episode's start): Diffusion Policy's 2nd obs step
    tactile   the pathway's per-frame features: the normalised image's uint8 frames (T-ResNet), or the
              frozen CMP / AE outputs, computed once per (dataset, checkpoint) and cached on disk
    privileged (N, 6) float, with PolicyConfig.privileged_weight > 0 only: the auxiliary target
              (policy.family.privileged: the task's fixture and part relative to the TCP) from the corpus's
              pose record, normalised per task with q01 / q99 of the training frames (`stats`)

Online tactile normalisation. At inference the episode's no-contact frame (policy.pretrain.data's background)
is not known in advance: the CMP trainer's median of the episode's contact-free frames needs the
whole episode. The policies therefore use a definition available online, the same in training and at
inference: the background of frame t is the mean of the episode's first min(t + 1, K) tactile frames
(K = TactileTokenConfig.background_frames, 3; episodes start in free space, before any contact with
the world). The frozen CMP / AE features are computed with it too.

The CMP's previous action is what it was trained on: the dataset's `observation.previous_action`
(the previous action command; zeros at an episode's start) where present, else state_t - state_{t-1}.
The runtime reproduces the same online (policy.family.runtime).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import torch

from assets.files import cache_home
from policy.family.action_space import chunk_targets, frame_labels, policy_state
from policy.family.config import TARGET_SPACES, PolicyConfig
from policy.family.instruction import encode_instructions
from policy.pretrain.config import TactileNormConfig
from policy.pretrain.data import (PREV_ACTION_KEY, STATE_KEY, TACTILE_KEY, StreamMismatchError, normalize_tactile,
                                  resize_frames)

ACTION_KEY = "action"
CONTROLLER_KEY = "observation.controller_target"  # tasks.env.CONTROLLER_TARGET
CACHE_VERSION = 1


def online_backgrounds(frames: torch.Tensor, k: int) -> torch.Tensor:
    """(T, 3, H, W) uint8 tactile frames -> (min(T, k), 3, H, W) float: row j = mean of frames 0..j.

    Frame t of the episode uses row min(t, k - 1): what an online policy has seen by then."""
    first = frames[:k].float()
    return torch.cumsum(first, 0) / torch.arange(1, len(first) + 1, dtype=torch.float32).view(-1, 1, 1, 1)


def dataset_fingerprint(root: str | Path) -> str:
    """A hash of a dataset's identity: every file under meta/ (content) and the data / video files (names, sizes)."""
    root = Path(root)
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if not p.is_file() or p.name.startswith(".tmp-"):
            continue
        rel = p.relative_to(root).as_posix()
        h.update(rel.encode())
        if rel.startswith("meta/"):
            h.update(p.read_bytes())
        else:
            h.update(str(p.stat().st_size).encode())
    return h.hexdigest()


def cache_dir() -> Path:
    """Where frozen-feature caches live: ``policy-features/`` under the tacsim cache root
    (``assets.files.cache_home``: ``$TACSIM_CACHE_DIR``, else ``~/.cache/tacsim``)."""
    return cache_home() / "policy-features"


def task_names(reader) -> dict[int, str]:
    import pyarrow.parquet as pq

    p = reader.root / "meta" / "tasks.parquet"
    if not p.is_file():
        return {}
    return {int(r["task_index"]): str(r["task"]) for r in pq.read_table(p).to_pylist()}


def check_policy_streams(reader, cfg: PolicyConfig, frozen_views: tuple[str, ...] = ()) -> None:
    """Raise StreamMismatchError naming every stream the method needs that the dataset lacks."""
    problems = []
    for key in (ACTION_KEY, STATE_KEY):
        if key not in reader.numeric_keys:
            problems.append(f"missing {key!r}")
        elif list(reader.features[key]["shape"]) != [7]:
            problems.append(f"{key!r} has shape {reader.features[key]['shape']}, the policy expects [7]")
    if cfg.action_space in TARGET_SPACES:
        if CONTROLLER_KEY not in reader.numeric_keys:
            problems.append(f"missing {CONTROLLER_KEY!r}, which action space 'target' learns from (a corpus made "
                            "before issue 30 lacks it: regenerate it with `tacsim generate`, or train with the "
                            "old interface, action_space 'delta')")
        elif list(reader.features[CONTROLLER_KEY]["shape"]) != [6]:
            problems.append(f"{CONTROLLER_KEY!r} has shape {reader.features[CONTROLLER_KEY]['shape']}, expected [6]")
    for v in dict.fromkeys((*cfg.obs.views, *frozen_views)):
        key = f"observation.images.{v}"
        if key not in reader.video_keys:
            problems.append(f"missing camera stream {key!r}")
    if cfg.tactile.kind != "none" and TACTILE_KEY not in reader.video_keys:
        problems.append(f"missing tactile stream {TACTILE_KEY!r}")
    if problems:
        hint = (" (a `--mode cmp` corpus keeps only the CMP's views: generate the policy corpus with --mode full)"
                if any("camera" in p for p in problems) else "")
        raise StreamMismatchError(f"{reader.root} cannot train {cfg.method}: " + "; ".join(problems) + hint
                                  + f". Streams present: {sorted(reader.features)}")


def _privileged_objects(reader, episodes) -> dict[int, tuple[str, str]]:
    """Each episode's task's (fixture, part) names (tasks.base.Task.scene_objects); raises StreamMismatchError for a
    corpus without the pose record the privileged target is read from, or a task that names no objects."""
    from tasks import TASKS, resolve_task  # the package registers every task

    if not reader.has_pose_record:
        raise StreamMismatchError(f"{reader.root} has no pose record, which the privileged auxiliary target is read "
                                  "from (a corpus made before it or with --no-pose-record): make it again with "
                                  "`tacsim generate`, or train with --privileged-weight 0")
    out = {}
    for e in episodes:
        draw = reader.episode_meta(e).get("draw") or {}
        if "task" not in draw:
            raise StreamMismatchError(f"{reader.root}: episode {e} names no task in its draw, so its scene objects "
                                      "are unknown: the privileged target needs a tacsim corpus")
        objects = TASKS[resolve_task(draw["task"])].scene_objects
        if len(objects) != 2:
            raise StreamMismatchError(f"task {draw['task']} names no scene_objects for the privileged target")
        out[e] = objects
    return out


class PolicyData:
    """All frames of a dataset (optionally one task), ready for a policy.

    Args:
        root: dataset root.
        cfg: the method's config.
        frozen: the frozen CMP / AE (policy.family.tactile_tokens.FrozenTactile) for tunit / restac, else None.
        frozen_id: identity of the frozen checkpoint (its file hash) for the feature cache.
        frozen_images: (views, size) the CMP reads (restac only).
        frozen_norm: the frozen model's tactile normalisation (its input size).
        episodes: restrict to these episode indices (e.g. one task's).
        use_cache: read / write the frozen-feature cache (policy.family.data.cache_dir()).
    Attributes:
        images, state, action, prev_row, last_row, episode, frame, task, instructions (task index -> text),
        tactile: dict of per-frame features, feature_seconds (time spent computing or loading them),
        cache_hit, draws (the training episodes' (global_seed, task, episode_index)), camera_size,
        tactile_hw, prev_action_source.
    """

    def __init__(self, root: str | Path, cfg: PolicyConfig, *, frozen=None, frozen_id: str | None = None,
                 frozen_images: tuple[tuple[str, ...], int] | None = None, frozen_norm: TactileNormConfig | None = None,
                 episodes: list[int] | None = None, use_cache: bool = True):
        import time

        from randomization.dataset.reader import DatasetReader

        self.root, self.cfg = Path(root), cfg
        reader = DatasetReader(root)
        if len(reader) == 0:
            raise StreamMismatchError(f"{root} holds no frames")
        check_policy_streams(reader, cfg, frozen_images[0] if frozen_images else ())
        cam_key = f"observation.images.{cfg.obs.views[0]}"
        self.camera_size = int(reader.features[cam_key]["shape"][0])
        self.tactile_hw = (tuple(int(x) for x in reader.features[TACTILE_KEY]["shape"][:2])
                           if TACTILE_KEY in reader.video_keys else None)
        self.prev_action_source = PREV_ACTION_KEY if PREV_ACTION_KEY in reader.numeric_keys else "state_diff"
        names = task_names(reader)
        eps = sorted(reader.episodes) if episodes is None else list(episodes)
        # Behaviour cloning learns from demonstrations: failed expert episodes a corpus stores flagged
        # (`generate --keep-failures`, for CMP corpora) are left out unless asked for by index.
        self.skipped_failures = [] if episodes is not None else [
            e for e in eps if not reader.episode_meta(e).get("success", True)]
        eps = [e for e in eps if e not in set(self.skipped_failures)]
        if not eps:
            why = (f" (all {len(self.skipped_failures)} are failed expert episodes stored with --keep-failures; "
                   "generate demonstrations without it)" if self.skipped_failures else "")
            raise StreamMismatchError(f"{root}: no episodes to train on{why}")
        self.episode_list = eps
        kind, k_bg = cfg.tactile.kind, cfg.tactile.background_frames
        s = cfg.obs.image_size
        tres_norm = TactileNormConfig(height=cfg.tactile.tresnet_height, width=cfg.tactile.tresnet_width_px)
        self.tresnet_norm = tres_norm
        key = None
        if kind in ("tunit", "restac"):
            key = hashlib.sha256(json.dumps({
                "v": CACHE_VERSION, "data": dataset_fingerprint(root), "frozen": frozen_id, "kind": kind,
                "episodes": eps, "bg": k_bg, "norm": str(frozen_norm), "images": str(frozen_images),
                "prev": self.prev_action_source}).encode()).hexdigest()[:24]
        cache_path = cache_dir() / f"{key}.pt" if key else None
        cached = None
        t0 = time.perf_counter()
        if cache_path is not None and use_cache and cache_path.is_file():
            cached = torch.load(cache_path, map_location="cpu", weights_only=True)
        load_seconds = time.perf_counter() - t0
        self.cache_hit = cached is not None
        priv_objects = _privileged_objects(reader, eps) if cfg.privileged_weight > 0 else None
        imgs, state, action, task, epi, frame, feats, chunks, priv = [], [], [], [], [], [], [], [], []
        tact, bg_rows, bgs = [], [], []
        self.draws = []
        feat_seconds = 0.0
        for e in eps:
            ep = reader.episode(e)
            n = len(ep["frame_index"])
            imgs.append(torch.stack([resize_frames(ep[f"observation.images.{v}"], s, s) for v in cfg.obs.views], 1))
            st = np.asarray(ep[STATE_KEY], np.float64).reshape(n, -1)
            act = np.asarray(ep[ACTION_KEY], np.float64).reshape(n, -1)
            if priv_objects is not None:
                from policy.family.privileged import privileged_targets
                track = reader.pose_track(e)
                priv.append(privileged_targets(track.layout, track.states, st[:, :3], priv_objects[e]))
            if cfg.action_space in TARGET_SPACES:
                ctrl = np.asarray(ep[CONTROLLER_KEY], np.float64).reshape(n, -1)
                if cfg.action_space == "target-tcp":
                    # Every chunk relative to the TCP at its query: labels per (frame, chunk entry).
                    after = np.concatenate([ctrl[1:], ctrl[-1:]])
                    chunks.append(chunk_targets(st[:, :6], after, act[:, 6], np.arange(n), cfg.horizon, "tcp")
                                  .astype(np.float32))
                st, act = policy_state(st, ctrl), frame_labels(ctrl, act)
                if cfg.action_space == "target-tcp":
                    act = chunks[-1][:, 0]
            state.append(st.astype(np.float32))
            action.append(act.astype(np.float32))
            task.append(np.asarray(ep["task_index"]).reshape(-1))
            epi.append(np.full(n, e))
            frame.append(np.arange(n))
            meta = reader.episode_meta(e)
            d = meta.get("draw")
            if d is not None:
                self.draws.append((int(d["global_seed"]), str(d["task"]), int(d["episode_index"])))
            if kind == "tresnet":
                t = resize_frames(ep[TACTILE_KEY], tres_norm.height, tres_norm.width)
                bg_rows.append(torch.arange(n).clamp(max=k_bg - 1) + sum(len(b) for b in bgs))
                bgs.append(online_backgrounds(t, k_bg))
                tact.append(t)
            elif cached is None and kind in ("tunit", "restac"):
                tf = time.perf_counter()
                feats.append(self._frozen_features(ep, n, frozen, frozen_norm, frozen_images, k_bg))
                feat_seconds += time.perf_counter() - tf
        self.images = torch.cat(imgs)
        self.state = torch.as_tensor(np.concatenate(state))
        self.action = torch.as_tensor(np.concatenate(action))
        # Action space "target-tcp": (N, H, 7) chunk labels, each relative to its query frame's TCP (`action`
        # holds their first entries); None: a chunk is rows t..t+H-1 of `action`.
        self.chunk_labels = torch.as_tensor(np.concatenate(chunks)) if chunks else None
        self.privileged = torch.as_tensor(np.concatenate(priv)) if priv else None
        self.privileged_stats = None  # (q01, q99) per stats row, set by stats(): what batches normalise with
        self.task = np.concatenate(task).astype(np.int64)
        self.episode = np.concatenate(epi).astype(np.int64)
        self.frame = np.concatenate(frame).astype(np.int64)
        self.instructions = {int(t): names.get(int(t), f"task {int(t)}") for t in np.unique(self.task)}
        # One row of normalisation stats per task, in task-index order; the runtime finds its row by the
        # instruction (the env's `task`).
        task_ids = sorted(self.instructions)
        self.stats_tasks = [self.instructions[t] for t in task_ids]
        self.stats_row = torch.as_tensor(np.searchsorted(np.asarray(task_ids), self.task), dtype=torch.long)
        # Row arithmetic for chunks and the previous observation, within each episode.
        starts = np.r_[0, np.flatnonzero(np.diff(self.episode)) + 1]
        ends = np.r_[starts[1:], len(self.episode)] - 1
        first = np.repeat(starts, ends - starts + 1)
        self.last_row = torch.as_tensor(np.repeat(ends, ends - starts + 1))
        self.prev_row = torch.as_tensor(np.maximum(np.arange(len(self.episode)) - 1, first))
        self.tactile: dict[str, torch.Tensor] = {}
        if kind == "tresnet":
            self.tactile_frames = torch.cat(tact)
            self.backgrounds = torch.cat(bgs)
            self.background_row = torch.cat(bg_rows)
        elif kind in ("tunit", "restac"):
            if cached is not None:
                self.tactile = cached
            else:
                self.tactile = {k: torch.cat([f[k] for f in feats]) for k in feats[0]}
                if use_cache:
                    cache_path.parent.mkdir(parents=True, exist_ok=True)
                    tmp = cache_path.with_name(f".tmp-{os.getpid()}-{cache_path.name}")
                    torch.save(self.tactile, tmp)
                    os.replace(tmp, cache_path)
        self.cache_path = cache_path
        # Seconds spent on the frozen features: computing them (a miss) or reading the cache (a hit).
        self.feature_seconds = feat_seconds if cached is None else load_seconds
        self._instr = {t: encode_instructions([txt], 1 << 16)[0][0] for t, txt in self.instructions.items()}

    def _frozen_features(self, ep: dict, n: int, frozen, norm: TactileNormConfig, images, k_bg: int) -> dict:
        t = resize_frames(ep[TACTILE_KEY], norm.height, norm.width)
        bg = online_backgrounds(t, k_bg)
        rows = torch.arange(n).clamp(max=k_bg - 1)
        if self.prev_action_source == PREV_ACTION_KEY:
            prev = np.asarray(ep[PREV_ACTION_KEY], np.float32).reshape(n, -1)
        else:
            st = np.asarray(ep[STATE_KEY], np.float32).reshape(n, -1)
            prev = np.diff(st, axis=0, prepend=st[:1])
        cams = None
        if images is not None:
            views, size = images
            cams = torch.stack([resize_frames(ep[f"observation.images.{v}"], size, size) for v in views], 1)
        out = []
        for i in range(0, n, 64):
            sl = slice(i, i + 64)
            x = normalize_tactile(t[sl], bg[rows[sl]], norm)
            out.append(frozen(None if cams is None else cams[sl].float() / 255.0,
                              torch.as_tensor(prev[sl]), x))
        keep = ("z",) if frozen.kind == "tunit" else ("logvar", "q", "h", "code")
        return {k: torch.cat([o[k] for o in out]) for k in keep}

    def __len__(self) -> int:
        return len(self.episode)

    def stats(self, rows: np.ndarray) -> dict:
        """q01 / q99 per task and dimension of actions and state over `rows` (the training frames).

        Returns {"action_lo", "action_hi", "state_lo", "state_hi"}: (len(stats_tasks) + 1, dim) arrays, row i
        task stats_tasks[i] and the last row all training frames pooled (for a task the policy never trained
        on: `tacsim eval` warns that such episodes measure transfer). A task without training frames (all of
        its episodes held out) gets the pooled stats too."""
        r = torch.as_tensor(rows, dtype=torch.long)
        q = torch.tensor([0.01, 0.99])
        keys = ("action_lo", "action_hi", "state_lo", "state_hi")
        out = {k: [] for k in keys + (("privileged_lo", "privileged_hi") if self.privileged is not None else ())}
        for i in range(len(self.stats_tasks) + 1):
            mine = r[self.stats_row[r] == i]
            mine = mine if len(mine) else r
            a = self.action[mine] if self.chunk_labels is None else self.chunk_labels[mine].flatten(0, 1)
            qa, qs = torch.quantile(a, q, dim=0), torch.quantile(self.state[mine], q, dim=0)
            for k, v in (("action_lo", qa[0]), ("action_hi", qa[1]), ("state_lo", qs[0]), ("state_hi", qs[1])):
                out[k].append(v.numpy())
            if self.privileged is not None:
                qp = torch.quantile(self.privileged[mine], q, dim=0)
                out["privileged_lo"].append(qp[0].numpy())
                out["privileged_hi"].append(qp[1].numpy())
        stats = {k: np.stack(v) for k, v in out.items()}
        if self.privileged is not None:
            self.privileged_stats = tuple(torch.as_tensor(stats[k]) for k in ("privileged_lo", "privileged_hi"))
        return stats

    def chunk_rows(self, idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Rows (B, H) of each frame's action chunk (clamped to its episode) and the padding mask."""
        steps = idx[:, None] + torch.arange(self.cfg.horizon)[None]
        last = self.last_row[idx][:, None]
        return torch.minimum(steps, last), steps > last

    def tactile_features(self, idx: torch.Tensor) -> dict:
        if self.cfg.tactile.kind == "tresnet":
            bg = self.backgrounds[self.background_row[idx]]
            return {"tactile": normalize_tactile(self.tactile_frames[idx], bg, self.tresnet_norm)}
        return {k: v[idx] for k, v in self.tactile.items()}

    def use_stats_tasks(self, tasks: list[str]) -> None:
        """Normalise with another task order (a frozen prefix's encoder's): every task here must be among them."""
        missing = [t for t in self.stats_tasks if t not in tasks]
        if missing:
            raise StreamMismatchError(f"{self.root}: the encoder was trained on {tasks}, not on {missing}: train the "
                                      "encoder on this corpus")
        where = torch.tensor([tasks.index(t) for t in self.stats_tasks], dtype=torch.long)
        self.stats_row = where[self.stats_row]
        self.stats_tasks = list(tasks)

    def _instruction_ids(self, idx: torch.Tensor, model, length: int | None = None) -> torch.Tensor:
        ids = [self._instr[int(t)] for t in self.task[idx.numpy()]]
        if length is None:
            length = min(max(len(i) for i in ids), model.instruction.max_bytes)
        instr = torch.zeros((len(ids), length), dtype=torch.long)
        for i, x in enumerate(ids):
            instr[i, :min(len(x), length)] = x[:length]
        return instr

    def prefix_batch(self, idx: torch.Tensor, model, images: torch.Tensor) -> dict:
        """The VLA prefix's inputs for rows `idx` (a frozen prefix's cache): every instruction padded to one length,
        so that every frame's cached prefix has the same number of tokens."""
        length = min(max(len(i) for i in self._instr.values()), model.instruction.max_bytes)
        instr = self._instruction_ids(idx, model, length)
        return {"images": images, "state": model.normalize_state(self.state[idx], self.stats_row[idx]),
                "instr_ids": instr, "instr_valid": instr != 0}

    def batch(self, idx, model, augment=None, copies=None) -> dict:
        """A model batch for frame rows `idx` (normalised with `model`'s stats); `augment` maps images.

        With a frozen prefix's cache (`frozen_cache`, policy.family.frozen_prefix) the batch holds the cached
        prefix (VLA) or ResNet maps (DP) of each row's copy `copies` (default 0, the plain one) instead of images."""
        idx = torch.as_tensor(np.asarray(idx), dtype=torch.long)
        cfg = self.cfg
        rows, _ = self.chunk_rows(idx)
        srow = self.stats_row[idx]
        cache = getattr(self, "frozen_cache", None)
        if cache is not None:
            return self._cached_batch(idx, rows, srow, model, cache, copies)
        if cfg.trunk == "dp":
            obs_rows = self._obs_rows(idx)
            images = self.images[obs_rows].float() / 255.0
            state = model.normalize_state(self.state[obs_rows], srow)
        else:
            images = self.images[idx].float() / 255.0
            state = model.normalize_state(self.state[idx], srow)
        if augment is not None:
            images = augment(images)
        instr = self._instruction_ids(idx, model)
        out = {"images": images, "state": state, "instr_ids": instr, "instr_valid": instr != 0, "stats_row": srow,
               "tactile": self.tactile_features(idx), "actions": model.normalize_actions(self.chunk(idx, rows), srow)}
        if self.privileged is not None:
            if self.privileged_stats is None:
                raise RuntimeError("PolicyData.stats() sets the privileged targets' normalisation: call it before "
                                   "batch()")
            lo, hi = (v[srow] for v in self.privileged_stats)
            out["privileged"] = model._norm(self.privileged[idx], lo, hi)
        return out

    def chunk(self, idx: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        """The (B, H, A) label chunks of frames `idx` (rows: their chunk rows, chunk_rows)."""
        return self.action[rows] if self.chunk_labels is None else self.chunk_labels[idx]

    def _obs_rows(self, idx: torch.Tensor) -> torch.Tensor:
        """(B, n_obs_steps) rows of the observations a Diffusion Policy sample conditions on: t-1 and t, or t."""
        return torch.stack([self.prev_row[idx], idx], 1) if self.cfg.dp.n_obs_steps == 2 else idx[:, None]

    def _cached_batch(self, idx, rows, srow, model, cache: dict, copies) -> dict:
        from policy.family.vla import PrefixCache

        c = torch.zeros(len(idx), dtype=torch.long) if copies is None else torch.as_tensor(copies, dtype=torch.long)
        cfg = self.cfg
        out = {"stats_row": srow, "tactile": self.tactile_features(idx),
               "actions": model.normalize_actions(self.chunk(idx, rows), srow)}
        if cfg.trunk == "dp":
            obs_rows = self._obs_rows(idx)
            out["maps"] = cache["maps"][c[:, None], obs_rows].float()
            out["state"] = model.normalize_state(self.state[obs_rows], srow)
            instr = self._instruction_ids(idx, model)
            out.update(instr_ids=instr, instr_valid=instr != 0)
        else:
            kv = cache["kv"][c, idx].float()  # B L 2 h P d
            out["prefix_cache"] = PrefixCache([(kv[:, i, 0], kv[:, i, 1]) for i in range(kv.shape[1])],
                                              cache["valid"][idx])
            out["state"] = model.normalize_state(self.state[idx], srow)
        return out
