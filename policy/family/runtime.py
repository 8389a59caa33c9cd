"""A trained policy as policy.interface.Policy: `policy.load(path)` -> reset / observe / act.

The loaded policy rebuilds the method from the checkpoint's resolved config, loads the EMA weights
(with the frozen CMP / tactile AE inside), and keeps the history a chunk needs since `reset`:

- the previous observation's images and state (Diffusion Policy's two observation steps; at an
  episode's first step the current one is repeated, as the training rows are clamped);
- the episode's first K tactile frames (the online no-contact background, policy.family.data);
- the CMP's previous action: the env action executed before this observation (zeros at the episode's
  start, as the factory records `observation.previous_action`): with action space "delta" the planned
  chunk's entry for this step; with "target" the env action that moved the observed controller target
  from the previous observation's to this one's (policy.family.action_space.env_action: the executed
  action after the env's clamp, where the corpus recorded the expert's command before it; the gripper
  as +-1 from the bit). For a CMP trained on state differences, state_t - state_{t-1}.
  This assumes the evaluator executes the chunk's entries in order, one per `observe` / `act`.

Action space "target" (issue 30): the state is policy.family.action_space.policy_state of the observation
(the preload read from `observation.controller_target`), normalised with the stats row of the episode's
task (found by the instruction, `obs["task"]`; a task it never trained on reads the stats of all its tasks
pooled); a chunk is un-normalised with the same row, its targets
returned as PolicyOutput.targets (base-frame poses) and its gripper entries snapped with hysteresis
(GripperSnap) in order, continuing from the state the executed entries of the previous chunk left.

All sampling noise comes from a generator seeded by `reset(seed)`: the same seed and observations
give the same actions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from policy.common.checkpoint import CheckpointError, load_checkpoint, load_weights
from policy.family import action_space as AS
from policy.family import config as PC
from policy.family.instruction import encode_instructions
from policy.family.model import KIND, build_model
from policy.interface import ObsRequirements, PolicyOutput
from policy.pretrain.config import TactileNormConfig
from policy.pretrain.data import PREV_ACTION_KEY, normalize_tactile, resize_frames

TACTILE_KEY = "observation.tactile.image"
STATE_KEY = "observation.state"
CONTROLLER_KEY = "observation.controller_target"




class LoadedPolicy:
    """A trained method behind the evaluator's interface (see policy.interface.Policy)."""

    def __init__(self, model, cfg: PC.PolicyConfig, run: dict, path: str | Path):
        self.model, self.cfg, self.run, self.path = model.eval(), cfg, run, Path(path)
        self.name = cfg.method
        tact = cfg.tactile.kind != "none"
        hw = run.get("tactile_hw")
        self.requirements = ObsRequirements(views=tuple(run["views"]), camera_size=int(run["camera_size"]),
                                            tactile=tact, tactile_scale=(hw[0] / 240.0) if hw else 1.0)
        self.n_action_steps = cfg.n_action_steps
        self.horizon = cfg.horizon  # actions a chunk holds: the most --execute can run of one
        # act() reads the current observation's images, and Diffusion Policy (n_obs_steps 2) the one before (_batch);
        # observe() only keeps them as that "previous" (policy.interface.Policy.image_history).
        self.image_history = cfg.dp.n_obs_steps if cfg.trunk == "dp" else 1
        self.training_draws = frozenset(tuple(d) for d in run["dataset"]["draws"])
        # The sensor model its corpus was made with (tacsim.gelsight.config.sensor_model_id; None for
        # checkpoints from before it was recorded): touch from another model is another input.
        self.sensor_model = run["dataset"].get("sensor_model")
        fr = run.get("frozen")
        self._frozen_norm = PC.from_dict(TactileNormConfig, fr["norm"]) if fr else None
        self._frozen_images = (tuple(fr["views"]), fr["image_size"]) if fr and fr["kind"] == "cmp" else None
        self._tres_norm = TactileNormConfig(height=cfg.tactile.tresnet_height, width=cfg.tactile.tresnet_width_px)
        self.targets = cfg.action_space in PC.TARGET_SPACES
        self.stats_tasks = list(run["stats_tasks"])
        self._space = AS.ActionSpaceConfig(gripper_open_above=cfg.gripper_open_above,
                                           gripper_close_below=cfg.gripper_close_below)
        self.reset(0)

    # ------------------------------------------------------------ interface

    def reset(self, seed: int) -> None:
        self._gen = torch.Generator().manual_seed(int(seed))
        self._prev_obs = None
        self._chunk, self._since = None, 0
        self._p_open = None  # the chunk's gripper outputs, for the snap ("target")
        self._snap = AS.GripperSnap(self._space)
        self._prev_action = np.zeros(7, np.float32)  # an env action (the CMP's input), whatever the policy predicts
        self._tactile_first: dict[tuple, list] = {}
        self._n = 0

    def observe(self, obs: dict) -> None:
        self._see(obs)

    def act(self, obs: dict) -> PolicyOutput:
        cur = self._see(obs)
        batch = self._batch(cur)
        with torch.no_grad():
            pred, diag = self.model.sample(batch, self._gen)
            out = self.model.unnormalize_actions(pred, batch["stats_row"])[0].double().numpy()
        info = {}
        for k, v in diag.items():
            info[k] = int(v[0]) if k == "code" else float(v[0])
        if not self.targets:
            actions = np.clip(out, -1.0, 1.0).astype(np.float32)
            self._chunk, self._since = actions, 0
            return PolicyOutput(actions=actions, info=info)
        # The bits the executed entries get, in order, from the state the previous chunk's executed ones left;
        # the snap itself advances in _see as each entry is executed.
        ahead = self._snap.copy()
        bits = np.array([ahead(p) for p in out[:, -1]], np.float64)
        if self.cfg.action_space == "target-tcp":  # relative to the TCP observed now
            pose = AS.target_pose(np.asarray(cur["state_raw"][:6], np.float64), out[:, :-1], "tcp")
        else:
            pose = AS.from_policy_pose(out[:, :-1])
        targets = np.concatenate([pose, bits[:, None]], axis=1)
        self._chunk, self._p_open, self._since = targets, out[:, -1].copy(), 0
        return PolicyOutput(targets=targets, info=info)

    # ------------------------------------------------------------ history

    def _see(self, obs: dict) -> dict:
        """Record one observation; returns its network-ready pieces (images, state, tactile, prev action)."""
        state = np.asarray(obs[STATE_KEY], np.float32).reshape(-1)
        ctrl = np.asarray(obs[CONTROLLER_KEY], np.float64).reshape(-1) if self.targets else None
        if self._n > 0:
            if self._chunk is not None:
                # One entry of the chunk was executed since the previous observation.
                j = min(self._since, len(self._chunk) - 1)
                if self.targets:
                    self._snap(self._p_open[j])
                    executed = AS.env_action(ctrl, self._prev_obs["ctrl"], self._chunk[j, 6], self._space)
                else:
                    executed = self._chunk[j]
                self._since += 1
            if self.run.get("prev_action_source") == PREV_ACTION_KEY:
                if self._chunk is not None:
                    self._prev_action = np.asarray(executed, np.float32)
            else:
                self._prev_action = state - self._prev_obs["state_raw"]
        s = self.cfg.obs.image_size
        images = torch.stack([resize_frames(np.asarray(obs[f"observation.images.{v}"])[None], s, s)[0]
                              for v in self.cfg.obs.views])
        policy_state = (AS.policy_state(state, ctrl).astype(np.float32) if self.targets else state)
        cur = {"images": images, "state_raw": state, "state": policy_state, "ctrl": ctrl,
               "prev_action": self._prev_action.copy(), "obs": obs}
        if self.cfg.tactile.kind != "none":
            # Every observation (observe or act) counts towards the episode's first-K background frames.
            cur["tactile"] = {norm: self._normalized_tactile(np.asarray(obs[TACTILE_KEY]), norm)
                              for norm in self._tactile_norms()}
        cur["prev"] = self._prev_obs if self._prev_obs is not None else cur
        self._prev_obs = {k: v for k, v in cur.items() if k not in ("prev", "tactile")}
        self._n += 1
        return cur

    def _tactile_norms(self) -> tuple[TactileNormConfig, ...]:
        return (self._tres_norm,) if self.cfg.tactile.kind == "tresnet" else (self._frozen_norm,)

    def _normalized_tactile(self, frame: np.ndarray, norm: TactileNormConfig) -> torch.Tensor:
        """(1, 3, h, w) normalised with the mean of the episode's first K frames seen so far."""
        key = (norm.height, norm.width)
        t = resize_frames(frame[None], norm.height, norm.width)
        first = self._tactile_first.setdefault(key, [])
        if len(first) < self.cfg.tactile.background_frames:
            first.append(t[0].float())
        return normalize_tactile(t, torch.stack(first).mean(0, keepdim=True), norm)

    def _batch(self, cur: dict) -> dict:
        m, cfg = self.model, self.cfg
        row = torch.tensor([self._stats_row(str(cur["obs"].get("task", "")))])
        if cfg.trunk == "dp":
            seen = [cur["prev"], cur] if cfg.dp.n_obs_steps == 2 else [cur]
            images = torch.stack([o["images"] for o in seen])[None].float() / 255.0
            state = m.normalize_state(torch.as_tensor(np.stack([o["state"] for o in seen]))[None], row)
        else:
            images = cur["images"][None].float() / 255.0
            state = m.normalize_state(torch.as_tensor(cur["state"])[None], row)
        ids, valid = encode_instructions([str(cur["obs"].get("task", ""))], m.instruction.max_bytes)
        tactile = {}
        kind = cfg.tactile.kind
        if kind == "tresnet":
            tactile = {"tactile": cur["tactile"][self._tres_norm]}
        elif kind in ("tunit", "restac"):
            x = cur["tactile"][self._frozen_norm]
            cams = None
            if self._frozen_images is not None:
                views, size = self._frozen_images
                frames = [np.asarray(cur["obs"][f"observation.images.{v}"])[None] for v in views]
                cams = torch.stack([resize_frames(f, size, size)[0] for f in frames])[None].float() / 255.0
            tactile = m.frozen(cams, torch.as_tensor(cur["prev_action"])[None], x)
        return {"images": images, "state": state, "instr_ids": ids, "instr_valid": valid, "tactile": tactile,
                "stats_row": row}

    def _stats_row(self, instruction: str) -> int:
        """The normalisation stats row of the episode's task, by its instruction; a task the policy never trained
        on reads the pooled row (the last; `tacsim eval` warns that such episodes measure transfer)."""
        if instruction in self.stats_tasks:
            return self.stats_tasks.index(instruction)
        return len(self.stats_tasks)


def load(path: str | Path) -> LoadedPolicy:
    """A trained policy (`tacsim train policy`) ready for closed loop.

    Raises:
        CheckpointError: no checkpoint there, or one of another kind (a CMP, a tactile AE).
    """
    ck = load_checkpoint(path)
    if ck["kind"] != KIND:
        raise CheckpointError(f"{path} holds a {ck['kind']} checkpoint, not a policy: pass a `tacsim train policy` "
                              "checkpoint")
    run = ck["config"]["run"]
    if "stats_tasks" not in run:
        raise CheckpointError(f"{path} was trained before issue 30 (delta actions on the hidden controller target, "
                              "pooled stats): retrain it with `tacsim train policy`")
    cfg = PC.from_dict(PC.PolicyConfig, ck["config"]["model"])
    frozen = _frozen_from_state(cfg, run, ck["inference_model"])
    model = build_model(cfg, frozen, run.get("frozen"), len(run["stats_tasks"]) + 1)
    load_weights(model, ck["inference_model"], path)
    pol = LoadedPolicy(model, cfg, run, path)
    pol.step = int(ck["step"])
    return pol


def _frozen_from_state(cfg: PC.PolicyConfig, run: dict, state: dict):
    """Rebuild the frozen CMP / AE module (its weights come with the policy's state dict)."""
    from policy.family.tactile_tokens import FrozenTactile
    from policy.pretrain import config as C
    from policy.pretrain.cmp import CrossModalPredictor
    from policy.pretrain.tactile_ae import TactileAutoencoder

    fr = run.get("frozen")
    if fr is None:
        return None
    if fr["kind"] == "cmp":
        return FrozenTactile("restac", CrossModalPredictor(C.from_dict(C.CMPConfig, fr["model_config"]),
                                                           freeze_ae=True))
    return FrozenTactile("tunit", TactileAutoencoder(C.from_dict(C.TactileAEConfig, fr["model_config"])))
