"""A policy as one module: observation encoder + instruction + state + tactile pathway + trunk (VLA or DP).

Batches are dicts of tensors (built by policy.family.data in training, policy.family.runtime online):

    images        (B, V, 3, S, S) float in [0, 1] (VLA), (B, n_obs_steps, V, 3, S, S) (DP)
    state         (B, S) (VLA), (B, n_obs_steps, S) (DP): normalised with the q01/q99 stats; S = cfg.state_dim
                  (16 for action spaces "target" / "target-tcp": TCP, gripper, preload; 7 for "delta")
    stats_row     (B,) long: the row of the per-task stats each sample is normalised with
    instr_ids, instr_valid   (B, L) UTF-8 byte ids and their mask (policy.family.instruction)
    tactile       the pathway's features (policy.family.tactile_tokens):
                  {"tactile"} | {"z"} | {"logvar", "q", "h", "code"}
    actions       (B, H, 7) normalised chunk (training only): controller targets + gripper bit ("target") or
                  env delta actions ("delta")
    privileged    (B, 6) normalised privileged state (training only, with cfg.privileged_weight > 0): the
                  auxiliary target policy.family.privileged defines, predicted from the current frame's image
                  tokens (VLA) or keypoints (DP) by a small head that inference never runs

The state enters the VLA as one token in the prefix (a linear embedding of the normalised 7-d state),
not pi0.5's 256-bin discretised text tokens: one token instead of seven, no shared text vocabulary
to keep, and no resolution lost to the bins; with a byte-level instruction encoder pi0.5's reason for
text-like state (reusing the VLM's tokenizer) does not apply.

Action and state normalisation: x -> 2 (x - q01) / (q99 - q01) - 1 per dimension (openpi's quantile
normalisation), with q01 / q99 of the training frames kept as buffers, so they travel with the weights.
The stats are per task (one row per task of the training set, issue 30): pooled over five tasks, the
free-space moves of one set the ranges and a spiral search's millimetres vanish below the network's error.
A dimension constant within a task (q01 == q99) normalises to -1 and comes back exactly.
Normalised values are clipped to [-NORM_CLIP, NORM_CLIP]: expert corpora have rare spikes far outside
the 1-99 % range (a rotation delta of -1.0 where q01 is -0.03 gives -55), and one such target would
dominate a batch's loss (openpi does not clip; Diffusion Policy's clip_sample bounds its samples to
[-1, 1] anyway).
"""

from __future__ import annotations

import torch
from torch import nn

from policy.family.config import PolicyConfig
from policy.family.diffusion_policy import DiffusionHead
from policy.family.frozen_prefix import freeze_prefix
from policy.family.flow_matching import euler_sample, flow_matching_loss
from policy.family.instruction import InstructionEmbedding
from policy.family.obs_encoder import ObservationEncoder
from policy.family.privileged import PRIVILEGED_DIM
from policy.family.tactile_tokens import FrozenTactile, make_pathway
from policy.family.vla import VLATransformer

NORM_CLIP = 2.0


class PolicyModel(nn.Module):
    """Every method's network. `frozen` is the CMP / tactile AE the pathway reads (None for the others)."""

    def __init__(self, cfg: PolicyConfig, frozen: FrozenTactile | None = None, *, latent_shape=None,
                 primitive_dim=None, stats_rows: int = 1):
        super().__init__()
        self.cfg = cfg
        self.is_vla = cfg.trunk == "vla"
        w = cfg.token_width
        self.obs = ObservationEncoder(cfg.obs, w if self.is_vla else None, 0 if self.is_vla else cfg.dp.keypoints)
        self.tactile = make_pathway(cfg.tactile, w, latent_shape=latent_shape, primitive_dim=primitive_dim)
        self.frozen = frozen
        a, s = cfg.action_dim, cfg.state_dim
        for name, dim in (("action_lo", a), ("action_hi", a), ("state_lo", s), ("state_hi", s)):
            self.register_buffer(name, torch.full((stats_rows, dim), -1.0 if name.endswith("lo") else 1.0))
        if self.is_vla:
            self.instruction = InstructionEmbedding(w, cfg.vla.max_instruction_bytes)
            self.state_proj = nn.Linear(s, w)
            self.vla = VLATransformer(cfg.vla, cfg.horizon, a, extra_suffix_tokens=int(self.tactile.has_token))
        else:
            self.instruction = InstructionEmbedding(cfg.dp.step_embed_dim, 64)
            cond = (cfg.dp.n_obs_steps * (self.obs.keypoint_dim + s) + cfg.dp.step_embed_dim
                    + (w if self.tactile.has_token else 0))
            self.dp = DiffusionHead(cfg.dp, a, cfg.horizon, cond)
        self.privileged_head = None
        if cfg.privileged_weight > 0:
            n_in = (self.obs.n_views * cfg.obs.grid ** 2 * w) if self.is_vla else self.obs.keypoint_dim
            self.privileged_head = nn.Sequential(nn.Linear(n_in, 256), nn.GELU(), nn.Linear(256, PRIVILEGED_DIM))

    # ------------------------------------------------------------ normalisation

    def set_stats(self, stats: dict) -> None:
        """Copy q01 / q99 of actions and state (numpy or tensors; (rows, dim): one row per task) into the buffers."""
        for key in ("action_lo", "action_hi", "state_lo", "state_hi"):
            v = torch.as_tensor(stats[key], dtype=torch.float32)
            getattr(self, key).copy_(v.reshape(getattr(self, key).shape))

    @staticmethod
    def _norm(x, lo, hi):
        return (2.0 * (x - lo) / (hi - lo).clamp(min=1e-6) - 1.0).clamp(-NORM_CLIP, NORM_CLIP)

    @staticmethod
    def _unnorm(x, lo, hi):
        return (x + 1.0) / 2.0 * (hi - lo).clamp(min=1e-6) + lo

    @staticmethod
    def _rows(buf: torch.Tensor, rows: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """The stats rows of a batch, shaped to broadcast against x (B, ..., D)."""
        r = buf[torch.as_tensor(rows, dtype=torch.long).reshape(-1)]
        return r.view(len(r), *([1] * (x.dim() - 2)), r.shape[-1])

    def normalize_actions(self, a, rows):
        return self._norm(a, self._rows(self.action_lo, rows, a), self._rows(self.action_hi, rows, a))

    def unnormalize_actions(self, a, rows):
        return self._unnorm(a, self._rows(self.action_lo, rows, a), self._rows(self.action_hi, rows, a))

    def normalize_state(self, s, rows):
        return self._norm(s, self._rows(self.state_lo, rows, s), self._rows(self.state_hi, rows, s))

    # ------------------------------------------------------------ conditioning

    def tactile_token(self, batch: dict) -> tuple[torch.Tensor | None, dict]:
        return self.tactile(batch["tactile"]) if self.tactile.has_token else (None, {})

    def prefix(self, batch: dict, img: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """VLA prefix tokens (B, P, W) and their validity (B, P): images, instruction bytes, state. `img`: the image
        tokens, when the caller computed them already."""
        img = self.obs.tokens(batch["images"]) if img is None else img
        txt = self.instruction(batch["instr_ids"])
        st = self.state_proj(batch["state"])[:, None]
        b = img.shape[0]
        valid = torch.cat([torch.ones((b, img.shape[1]), dtype=torch.bool), batch["instr_valid"],
                           torch.ones((b, 1), dtype=torch.bool)], dim=1)
        return torch.cat([img, txt, st], dim=1), valid

    def dp_keypoints(self, batch: dict) -> torch.Tensor:
        """(B, T, V * K * 2) keypoints per observation step, from `images` (B, T, V, 3, S, S) or, with a frozen
        trunk, its cached feature `maps` (B, T, V, C, g, g)."""
        if "maps" in batch:
            maps = batch["maps"]
            b, t = maps.shape[:2]
            return self.obs.keypoints_from_maps(maps.flatten(0, 1)).view(b, t, -1)
        imgs = batch["images"]  # B T V 3 S S
        b, t = imgs.shape[:2]
        return self.obs.keypoints(imgs.flatten(0, 1)).view(b, t, -1)

    def dp_condition(self, batch: dict, token: torch.Tensor | None, feats: torch.Tensor | None = None) -> torch.Tensor:
        """DP's global conditioning: per observation step [views' keypoints, state], the instruction, the token.
        `feats`: the keypoints (dp_keypoints), when the caller computed them already."""
        feats = self.dp_keypoints(batch) if feats is None else feats
        obs = torch.cat([feats, batch["state"]], dim=-1).flatten(1)
        e = self.instruction(batch["instr_ids"])
        m = batch["instr_valid"][..., None].float()
        text = (e * m).sum(1) / m.sum(1).clamp(min=1.0)
        parts = [obs, text] + ([token] if token is not None else [])
        return torch.cat(parts, dim=-1)

    # ------------------------------------------------------------ training and sampling

    def loss(self, batch: dict) -> dict:
        """{"loss": the action loss, flow-matching (VLA) or epsilon-prediction (DP) MSE on normalised actions, plus
        privileged_weight x the auxiliary one; with an auxiliary head also "action_loss" and "privileged_loss"}."""
        token, _ = self.tactile_token(batch)
        actions = batch["actions"]
        if self.is_vla:
            extra = None if token is None else token[:, None]
            if "prefix_cache" in batch:  # a frozen prefix: its keys and values were computed once
                cache = batch["prefix_cache"]

                def velocity(x_t, t):
                    return self.vla.velocity(cache, x_t, t, extra)

                return {"loss": flow_matching_loss(velocity, actions)}
            img = self.obs.tokens(batch["images"])
            prefix, valid = self.prefix(batch, img)

            def velocity(x_t, t):
                return self.vla.forward_joint(prefix, valid, x_t, t, extra)[0]

            return self._with_privileged(flow_matching_loss(velocity, actions), batch, img=img)
        feats = self.dp_keypoints(batch)
        return self._with_privileged(self.dp.loss(actions, self.dp_condition(batch, token, feats)), batch,
                                     keypoints=feats)

    def privileged_features(self, batch: dict, img: torch.Tensor | None = None,
                            keypoints: torch.Tensor | None = None) -> torch.Tensor:
        """(B, F) what the auxiliary head reads: the current frame's image tokens (VLA) or keypoints (DP); `img` /
        `keypoints`: those the caller computed already (obs.tokens, dp_keypoints)."""
        if self.is_vla:
            return (self.obs.tokens(batch["images"]) if img is None else img).flatten(1)
        return (self.dp_keypoints(batch) if keypoints is None else keypoints)[:, -1]

    def _with_privileged(self, action_loss: torch.Tensor, batch: dict, **features) -> dict:
        """The loss terms, the auxiliary one predicted from privileged_features(batch, **features)."""
        if self.privileged_head is None:
            return {"loss": action_loss}
        if "privileged" not in batch:
            raise KeyError("this policy trains an auxiliary privileged-state head: its batches need 'privileged' "
                           "(policy.family.data.PolicyData with the corpus's pose record)")
        pred = self.privileged_head(self.privileged_features(batch, **features))
        aux = torch.nn.functional.mse_loss(pred, batch["privileged"])
        return {"loss": action_loss + self.cfg.privileged_weight * aux, "action_loss": action_loss.detach(),
                "privileged_loss": aux.detach()}

    @torch.no_grad()
    def sample(self, batch: dict, generator: torch.Generator | None = None) -> tuple[torch.Tensor, dict]:
        """A normalised action chunk (B, H, 7) and the pathway's diagnostics {name: (B,) tensor}.

        VLA: the prefix is encoded once (cached keys / values), then `euler_steps` Euler steps from
        Gaussian noise drawn from `generator`. DP: DDIM from noise drawn from `generator`.
        """
        token, diag = self.tactile_token(batch)
        b = len(batch["state"])
        if self.is_vla:
            cache = batch.get("prefix_cache")
            if cache is None:
                prefix, valid = self.prefix(batch)
                cache = self.vla.encode_prefix(prefix, valid)
            extra = None if token is None else token[:, None]
            noise = torch.randn((b, self.cfg.horizon, self.cfg.action_dim), generator=generator)
            out = euler_sample(lambda x, t: self.vla.velocity(cache, x, t, extra), noise, self.cfg.vla.euler_steps)
        else:
            out = self.dp.sample(self.dp_condition(batch, token), generator)
        return out, diag


def count_parameters(model: nn.Module, trainable_only: bool = True) -> int:
    return sum(p.numel() for p in model.parameters() if p.requires_grad or not trainable_only)


KIND = "policy"  # the checkpoint kind (policy.common.training.Workspace) of a trained policy


def build_model(cfg: PolicyConfig, frozen: FrozenTactile | None, frozen_info: dict | None,
                stats_rows: int = 1) -> PolicyModel:
    """The method's network; `stats_rows`: rows of normalisation stats (the training set's tasks, and pooled)."""
    kw = {"stats_rows": stats_rows}
    if frozen_info is not None:
        kw["latent_shape"] = tuple(frozen_info["latent_shape"])
        kw["primitive_dim"] = frozen_info.get("primitive_dim")
    model = PolicyModel(cfg, frozen, **kw)
    if cfg.prefix == "frozen":  # the encoder's weights (frozen_prefix.adopt_prefix); training never moves them
        freeze_prefix(model)
    return model
