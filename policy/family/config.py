"""Frozen configs of the policies (ResTacVLA and its baselines), their presets and the method registry.

A method is a named configuration of shared parts (STYLE.md "Policies as one family"): one observation
encoder (ResNet-18 per view), one trunk (the flow-matching VLA or the Diffusion Policy UNet) and one
tactile pathway (none, T-ResNet, T-UniT, ResTac and its ablations). `method_config(name, preset)`
returns the resolved `PolicyConfig`; every checkpoint stores it (`to_dict`) and is rebuilt from it.

Presets: `smoke` (tests: seconds), `cpu` (this 2-core machine; sizes chosen from the measurement in
BENCHMARKS.md "Policies"), `paper` (openpi-like widths for a GPU).
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field, fields

from policy.pretrain.config import ConfigError
from tacsim.plain import to_plain
from tacsim.view_cameras import CAMERA_VIEWS

METHODS = ("vla", "vla-tresnet", "vla-tunit", "restacvla", "restacvla-novq", "restacvla-nogate", "dp", "dp-restac")
TACTILE_KINDS = ("none", "tresnet", "tunit", "restac")


class UnknownMethodError(ValueError):
    """A method name that is not one of METHODS."""


@dataclass(frozen=True)
class ObsEncoderConfig:
    """Cameras -> features: one ResNet-18 (GroupNorm, from scratch) shared by the views.

    views: camera views in the order their tokens / features are laid out.
    image_size: square size the camera frames are resized to (pixels).
    resnet_width: channels of the first ResNet stage (64 in ResNet-18).
    """

    views: tuple[str, ...] = CAMERA_VIEWS
    image_size: int = 224
    resnet_width: int = 64

    def __post_init__(self):
        object.__setattr__(self, "views", tuple(self.views))
        bad = [v for v in self.views if v not in CAMERA_VIEWS]
        if bad or not self.views:
            raise ConfigError(f"views must be a non-empty subset of base, side, wrist, got {self.views}")
        if self.image_size < 32:
            raise ConfigError(f"image_size must be >= 32 pixels (ResNet-18 downsamples 32x), got {self.image_size}")

    @property
    def grid(self) -> int:
        """Side of ResNet-18's final feature map (stride-2 conv, max pool, three stride-2 stages)."""
        s = self.image_size
        for _ in range(5):
            s = (s + 1) // 2
        return s


@dataclass(frozen=True)
class TactileTokenConfig:
    """Which tactile pathway feeds the trunk one token (or none).

    kind: none | tresnet (tactile image -> ResNet-18, end to end) | tunit (frozen tactile-AE latent z ->
      small conv) | restac (frozen CMP -> primitive q_t or event vector h_t, surprise-aware gate).
    restac_input: "q" (the contact primitive, the paper's) or "h" (the continuous event vector: "w/o VQ").
    gate: "sigma" (g_t = sigmoid(MLP(log-variance)), the surprise-aware gate) or "one" (g_t = 1: "w/o gating").
    gate_hidden: hidden width of the gate's MLP.
    tresnet_width: first-stage width of T-ResNet's ResNet-18.
    tresnet_height, tresnet_width_px: size of the normalised tactile image T-ResNet reads (128x160 as UniT).
    tunit_channels: channels of T-UniT's small conv over z.
    background_frames: the online no-contact background is the mean of the episode's first
      `background_frames` tactile frames seen so far (see policy.family.data.online_backgrounds).
    """

    kind: str = "none"
    restac_input: str = "q"
    gate: str = "sigma"
    gate_hidden: int = 16
    tresnet_width: int = 64
    tresnet_height: int = 128
    tresnet_width_px: int = 160
    tunit_channels: int = 32
    background_frames: int = 3

    def __post_init__(self):
        if self.kind not in TACTILE_KINDS:
            raise ConfigError(f"tactile kind must be one of {', '.join(TACTILE_KINDS)}, got {self.kind!r}")
        if self.restac_input not in ("q", "h"):
            raise ConfigError(f"restac_input must be q or h, got {self.restac_input!r}")
        if self.gate not in ("sigma", "one"):
            raise ConfigError(f"gate must be sigma or one, got {self.gate!r}")
        if self.background_frames < 1:
            raise ConfigError("background_frames must be >= 1")


@dataclass(frozen=True)
class VLAConfig:
    """The flow-matching VLA (pi0 / pi0.5 layout, REFERENCE.md "Flow matching as in openpi").

    width, depth, heads, mlp_ratio: the transformer (one set of weights for the prefix, one for the
      action expert, joint attention per layer, as pi0's mixture of two transformers).
    max_instruction_bytes: instruction tokens (UTF-8 bytes) kept; longer ones are cut.
    euler_steps: integration steps of the sampler from t = 1 (noise) to t = 0.
    time_min_period, time_max_period: the sinusoidal embedding of t (openpi's 4e-3 and 4.0).
    """

    width: int = 1024
    depth: int = 18
    heads: int = 8
    mlp_ratio: float = 4.0
    max_instruction_bytes: int = 64
    euler_steps: int = 10
    time_min_period: float = 4e-3
    time_max_period: float = 4.0

    def __post_init__(self):
        if self.width % self.heads:
            raise ConfigError(f"width {self.width} must be a multiple of heads {self.heads}")
        if self.euler_steps < 1 or self.depth < 1:
            raise ConfigError("euler_steps and depth must be >= 1")


@dataclass(frozen=True)
class DPConfig:
    """Diffusion Policy (REFERENCE.md "Diffusion Policy"): a conditional 1-D UNet over the action chunk.

    down_dims: channels per UNet level (len - 1 downsamplings of the horizon).
    kernel_size, n_groups: conv kernel and GroupNorm groups (5 and 8).
    step_embed_dim: width of the diffusion-step embedding.
    n_obs_steps: observation steps in the conditioning: 2 (t-1 and t, the reference's) or 1 (t alone).
    num_train_timesteps, beta_schedule, prediction_type, clip_sample, clip_sample_range, beta_start,
      beta_end: DDPMScheduler's arguments (all passed: the library's defaults differ).
    num_inference_steps: DDIM steps at inference.
    keypoints: spatial-softmax keypoints per view (robomimic's SpatialSoftmax, which Diffusion Policy's image
      encoder uses in place of global average pooling, so the image features keep where things are).
    """

    down_dims: tuple[int, ...] = (512, 1024, 2048)
    kernel_size: int = 5
    n_groups: int = 8
    step_embed_dim: int = 128
    n_obs_steps: int = 2
    num_train_timesteps: int = 100
    beta_schedule: str = "squaredcos_cap_v2"
    beta_start: float = 0.0001
    beta_end: float = 0.02
    prediction_type: str = "epsilon"
    clip_sample: bool = True
    clip_sample_range: float = 1.0
    num_inference_steps: int = 10
    keypoints: int = 32

    def __post_init__(self):
        object.__setattr__(self, "down_dims", tuple(self.down_dims))
        if any(d % self.n_groups for d in self.down_dims):
            raise ConfigError(f"down_dims {self.down_dims} must be multiples of n_groups {self.n_groups}")
        if not 1 <= self.num_inference_steps <= self.num_train_timesteps:
            raise ConfigError("num_inference_steps must be in [1, num_train_timesteps]")
        if self.n_obs_steps not in (1, 2):
            raise ConfigError(f"n_obs_steps must be 1 (this observation) or 2 (the one before too), got {self.n_obs_steps}")


@dataclass(frozen=True)
class PolicyTrainConfig:
    """Behaviour-cloning settings (openpi / Diffusion Policy recipes, scaled to the preset).

    AdamW (0.9, 0.95), linear warm-up then cosine decay to 10 % of lr, gradient clipping, EMA of the
    weights (evaluated and saved for inference with EMA). image_shift_px: random shift (pad + crop) of
    the camera images, each way; color_jitter: brightness / contrast / saturation jitter amplitude
    (0 = off); touch is never augmented. val_fraction: share of episodes held out (by index) for the
    validation loss; val_frames: frames the sampled-chunk MSE is evaluated on. feature_copies: with a frozen
    prefix (PolicyConfig.prefix), augmented copies of each frame's cached features beside the plain one (the
    augmentation is then drawn once per copy, not per step). keep_every: also keep the checkpoint of every
    keep_every-th step as OUT.stepN.pt (a learning curve's evaluations; 0: only the latest).
    """

    steps: int = 30000
    batch_size: int = 32
    lr: float = 1e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 1000
    grad_clip: float = 1.0
    ema_decay: float = 0.99
    seed: int = 0
    eval_every: int = 2000
    save_every: int = 1000
    log_every: int = 100
    val_fraction: float = 0.1
    val_frames: int = 256
    image_shift_px: int = 8
    color_jitter: float = 0.2
    num_threads: int = 1
    feature_copies: int = 1
    keep_every: int = 0

    def __post_init__(self):
        if self.feature_copies < 0:
            raise ConfigError(f"feature_copies must be >= 0, got {self.feature_copies}")
        if self.keep_every < 0:
            raise ConfigError(f"keep_every must be >= 0, got {self.keep_every}")
        if self.steps < 0 or self.batch_size < 1:
            raise ConfigError("steps must be >= 0 and batch_size >= 1")
        if self.lr <= 0:
            raise ConfigError(f"lr must be positive, got {self.lr}")
        if not 0.0 <= self.ema_decay < 1.0:
            raise ConfigError(f"ema_decay must be in [0, 1), got {self.ema_decay}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")


ACTION_SPACES = ("target", "target-tcp", "delta")
PREFIXES = ("trained", "frozen")
# The state each action space reads: policy.family.action_space.policy_state (TCP, gripper, preload) or the
# env's observation.state; and what it predicts: a frame-"base" target (xyz, 6-D rotation) and the gripper
# bit, or the env's delta action.
STATE_DIMS = {"target": 16, "target-tcp": 16, "delta": 7}
ACTION_DIMS = {"target": 10, "target-tcp": 7, "delta": 7}
# Action spaces whose policies answer with controller targets (PolicyOutput.targets) and read the preload.
TARGET_SPACES = ("target", "target-tcp")


@dataclass(frozen=True)
class PolicyConfig:
    """One method: trunk (vla | dp), observation encoder, tactile pathway, chunking.

    horizon: actions per chunk (H); n_action_steps: executed before re-planning. 2 (was 8, issue 30): at 20 Hz
        an 8-step chunk runs 0.4 s open loop through the first touch; on PegInHole's 20 evaluation draws, the four
        policies trained on the old expert's demonstrations succeeded 24 times with 2 and not 8 against 5 the
        other way (results/PILOTS.md "Interface pilot, second part"; DP 15/20 against 6/20, restacvla 10/20 against 2/20);
        the three on the force-bounded expert's showed no difference (11 against 15).
    action_space: "target" (issue 30): the policy predicts the controller target after each action
        (policy.family.action_space, frame "base") and a gripper bit snapped with hysteresis, and reads a
        16-d state with the preload; "target-tcp": the same targets relative to the TCP observed at the chunk's
        query (frame "tcp" of policy.family.action_space: a chunk's positions and rotation vectors are offsets from
        where the hand is, so "keep pushing 2 mm below it" needs no absolute depth); "delta": the env's own 7-d delta action and the 7-d state (the
        interface before issue 30, kept to measure the two against each other).
    gripper_open_above, gripper_close_below: the gripper snap's hysteresis ("target" only).
    prefix: "trained": every weight trains (end to end); "frozen": the observation side comes from a shared
        encoder checkpoint (`--encoder`, a `vla` trained end to end on the corpus: the stand-in for the paper's
        pre-trained VLM) and does not train: for the VLA the cameras' ResNet, the instruction and state
        embeddings and every layer's prefix weights, for DP the ResNet. Each method then trains on cached
        per-frame prefix keys / values (VLA) or ResNet maps (DP) (policy.family.frozen_prefix).
    privileged_weight: weight of the auxiliary loss that predicts the sim's privileged state (the task's fixture
        and part positions relative to the TCP, policy.family.privileged) from the image features, beside the
        action loss; 0 (the default): no auxiliary head. A training target only, never an input; it needs a
        corpus with the pose record and shapes the ResNet of a policy trained end to end (a frozen prefix
        reads the encoder's features as they are).
    """

    method: str = "vla"
    trunk: str = "vla"
    obs: ObsEncoderConfig = field(default_factory=ObsEncoderConfig)
    tactile: TactileTokenConfig = field(default_factory=TactileTokenConfig)
    vla: VLAConfig | None = None
    dp: DPConfig | None = None
    horizon: int = 16
    n_action_steps: int = 2
    action_dim: int = 10
    state_dim: int = 16
    action_space: str = "target"
    gripper_open_above: float = 0.7
    gripper_close_below: float = 0.3
    prefix: str = "trained"
    privileged_weight: float = 0.0

    def __post_init__(self):
        if not self.privileged_weight >= 0.0:
            raise ConfigError(f"privileged_weight must be >= 0, got {self.privileged_weight}")
        if self.privileged_weight > 0 and self.prefix == "frozen":
            raise ConfigError("privileged_weight shapes the image features, which a frozen prefix does not train: give "
                              "it to the encoder's training instead")
        if self.prefix not in PREFIXES:
            raise ConfigError(f"prefix must be one of {PREFIXES}, got {self.prefix!r}")
        if self.action_space not in ACTION_SPACES:
            raise ConfigError(f"action_space must be one of {ACTION_SPACES}, got {self.action_space!r}")
        want = STATE_DIMS[self.action_space], ACTION_DIMS[self.action_space]
        if (self.state_dim, self.action_dim) != want:
            raise ConfigError(f"action_space {self.action_space!r} reads a {want[0]}-d state and predicts {want[1]}-d "
                              f"actions, got state_dim {self.state_dim} and action_dim {self.action_dim}")
        if not 0.0 <= self.gripper_close_below <= self.gripper_open_above <= 1.0:
            raise ConfigError("gripper thresholds need 0 <= gripper_close_below <= gripper_open_above <= 1, got "
                              f"{self.gripper_close_below} and {self.gripper_open_above}")
        if self.trunk not in ("vla", "dp"):
            raise ConfigError(f"trunk must be vla or dp, got {self.trunk!r}")
        if (self.trunk == "vla") != (self.vla is not None) or (self.trunk == "dp") != (self.dp is not None):
            raise ConfigError("a vla trunk needs a VLAConfig (and no DPConfig), a dp trunk a DPConfig")
        if not 1 <= self.n_action_steps <= self.horizon:
            raise ConfigError(f"n_action_steps must be in [1, horizon={self.horizon}], got {self.n_action_steps}")
        if self.trunk == "dp" and self.horizon % 2 ** (len(self.dp.down_dims) - 1):
            raise ConfigError(f"horizon {self.horizon} must be divisible by 2^(levels-1) of down_dims "
                              f"{self.dp.down_dims}")

    @property
    def token_width(self) -> int:
        """Width of the tactile token (the expert's width for the VLA, a conditioning width for DP)."""
        return self.vla.width if self.vla is not None else self.dp.step_embed_dim


# ---------------------------------------------------------------- serialisation


def to_dict(cfg) -> dict:
    return to_plain(cfg)


def _hint_class(hint):
    """The dataclass a (possibly Optional) type hint names, else None."""
    for cand in (hint, *typing.get_args(hint)):
        if dataclasses.is_dataclass(cand):
            return cand
    return None


def from_dict(cls, data: dict):
    """Rebuild a (nested) config dataclass from `to_dict` output; unknown fields are an error."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in fields(cls)}
    bad = set(data) - known
    if bad:
        raise ConfigError(f"unknown field(s) {', '.join(sorted(bad))} for {cls.__name__}; known: {', '.join(known)}")
    kw = {}
    for k, v in data.items():
        sub = _hint_class(hints[k])
        if sub is not None and isinstance(v, dict):
            kw[k] = from_dict(sub, v)
        else:
            kw[k] = tuple(v) if isinstance(v, list) else v
    return cls(**kw)


# ---------------------------------------------------------------- presets and registry

PRESETS = ("smoke", "cpu", "paper")


def _check_preset(preset: str) -> None:
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; use smoke, cpu or paper")


def obs_preset(preset: str) -> ObsEncoderConfig:
    _check_preset(preset)
    if preset == "smoke":
        return ObsEncoderConfig(image_size=32, resnet_width=8)
    if preset == "cpu":
        # 3x3 spatial tokens per view (27 image tokens); width 16 keeps a 3-view encode at a few ms.
        return ObsEncoderConfig(image_size=80, resnet_width=16)
    return ObsEncoderConfig(image_size=224, resnet_width=64)


def vla_preset(preset: str) -> VLAConfig:
    _check_preset(preset)
    if preset == "smoke":
        return VLAConfig(width=32, depth=2, heads=2, max_instruction_bytes=48)
    if preset == "cpu":
        return VLAConfig(width=128, depth=4, heads=4, max_instruction_bytes=48)
    # openpi's action expert is width 1024 (gemma_300m), 18 layers, 8 heads; here the prefix stack is as wide.
    return VLAConfig(width=1024, depth=18, heads=8, max_instruction_bytes=64)


def dp_preset(preset: str) -> DPConfig:
    _check_preset(preset)
    if preset == "smoke":
        return DPConfig(down_dims=(16, 32), step_embed_dim=16, num_inference_steps=4)
    if preset == "cpu":
        return DPConfig(down_dims=(64, 128, 256), step_embed_dim=64)
    return DPConfig(down_dims=(512, 1024, 2048), step_embed_dim=128)  # Diffusion Policy's CNN size


def tactile_token_preset(preset: str, kind: str = "none", **kw) -> TactileTokenConfig:
    _check_preset(preset)
    if preset == "smoke":
        base = dict(tresnet_width=8, tresnet_height=32, tresnet_width_px=40, tunit_channels=8, gate_hidden=8)
    elif preset == "cpu":
        base = dict(tresnet_width=16, tresnet_height=64, tresnet_width_px=80, tunit_channels=16)
    else:
        base = dict(tresnet_width=64, tresnet_height=128, tresnet_width_px=160, tunit_channels=32)
    return TactileTokenConfig(kind=kind, **{**base, **kw})


def train_preset(preset: str) -> PolicyTrainConfig:
    _check_preset(preset)
    if preset == "smoke":
        return PolicyTrainConfig(steps=8, batch_size=4, lr=1e-3, warmup_steps=2, eval_every=4, save_every=4,
                                 log_every=2, val_fraction=0.25, val_frames=8, image_shift_px=2, ema_decay=0.9)
    if preset == "cpu":
        return PolicyTrainConfig(steps=2000, batch_size=32, lr=3e-4, warmup_steps=200, eval_every=500,
                                 save_every=250, log_every=50, val_fraction=0.1, val_frames=128, image_shift_px=4,
                                 ema_decay=0.995)
    return PolicyTrainConfig(steps=30000, batch_size=32, lr=1e-4, warmup_steps=1000, eval_every=2000,
                             save_every=1000, log_every=100, image_shift_px=10, ema_decay=0.999)


# method -> (trunk, tactile kind, tactile overrides)
_REGISTRY = {
    "vla": ("vla", "none", {}),
    "vla-tresnet": ("vla", "tresnet", {}),
    "vla-tunit": ("vla", "tunit", {}),
    "restacvla": ("vla", "restac", {"restac_input": "q", "gate": "sigma"}),
    "restacvla-novq": ("vla", "restac", {"restac_input": "h", "gate": "sigma"}),
    "restacvla-nogate": ("vla", "restac", {"restac_input": "q", "gate": "one"}),
    "dp": ("dp", "none", {}),
    "dp-restac": ("dp", "restac", {"restac_input": "q", "gate": "sigma"}),
}
assert tuple(_REGISTRY) == METHODS


def check_method(method: str) -> None:
    if method not in _REGISTRY:
        raise UnknownMethodError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")


def method_config(method: str, preset: str = "cpu", action_space: str = "target") -> PolicyConfig:
    """The resolved config of a method at a preset (and action space, PolicyConfig.action_space).

    Raises:
        UnknownMethodError: `method` is not one of METHODS.
        ConfigError: unknown preset.
    """
    check_method(method)
    trunk, kind, over = _REGISTRY[method]
    tac = tactile_token_preset(preset, kind, **over)
    if action_space not in ACTION_SPACES:
        raise ConfigError(f"action_space must be one of {ACTION_SPACES}, got {action_space!r}")
    space = {"action_space": action_space, "state_dim": STATE_DIMS[action_space],
             "action_dim": ACTION_DIMS[action_space]}
    if trunk == "vla":
        return PolicyConfig(method=method, trunk="vla", obs=obs_preset(preset), tactile=tac, vla=vla_preset(preset),
                            **space)
    return PolicyConfig(method=method, trunk="dp", obs=obs_preset(preset), tactile=tac, dp=dp_preset(preset), **space)


def replace(cfg, **kw):
    return dataclasses.replace(cfg, **kw)
