"""Frozen configs of the tactile autoencoder, the Cross-Modal Predictor (CMP) and their trainers.

Sizes follow REFERENCE.md ("Details from the authors' public code" and "UniT"); the `paper` preset
uses them, the `smoke` preset shrinks every width and image so a test trains in seconds on a CPU.
Every checkpoint stores the resolved config (`to_dict`) and is rebuilt from it (`from_dict`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields
from typing import Any

from tacsim.plain import to_plain
from tacsim.view_cameras import CAMERA_VIEWS


class ConfigError(ValueError):
    """A config field has an impossible value; the message names the field and what is allowed."""


def _build(cls, data: dict):
    known = {f.name: f for f in fields(cls)}
    bad = set(data) - set(known)
    if bad:
        raise ConfigError(f"unknown field(s) {', '.join(sorted(bad))} for {cls.__name__}; known: {', '.join(known)}")
    kw = {}
    for k, v in data.items():
        sub = _NESTED.get((cls.__name__, k))
        if sub is not None:
            kw[k] = _build(sub, v)
        else:
            kw[k] = tuple(v) if isinstance(v, list) else v
    return cls(**kw)


@dataclass(frozen=True)
class TactileNormConfig:
    """How a tactile frame (sim or a real GelSight Mini) becomes the network's input in [-1, 1].

    mode: "subtract" ((frame - background) / 255 * gain), "divide" ((frame / background - 1) * gain)
      or "raw" (frame / 127.5 - 1, as UniT). The background is the episode's no-contact frame
      (median of its frames with contact == 0, else its first `background_frames` frames).
    height, width: the size every tactile frame is resized to (bilinear), 128x160 as UniT.
    """

    mode: str = "subtract"
    height: int = 128
    width: int = 160
    gain: float = 4.0
    background_frames: int = 5

    def __post_init__(self):
        if self.mode not in ("subtract", "divide", "raw"):
            raise ConfigError(f"tactile norm mode must be subtract, divide or raw, got {self.mode!r}")
        if self.height < 8 or self.width < 8:
            raise ConfigError(f"tactile size must be at least 8x8, got {self.height}x{self.width}")


@dataclass(frozen=True)
class TactileAEConfig:
    """UniT-style VQ-GAN-lite: conv encoder -> 1x1 conv to `latent_channels` -> (optional VQ) -> decoder.

    "Lite": no discriminator and no perceptual loss (L1 + MSE only). The downstream latent z is the
    pre-quantisation one, as UniT's policies use it. Spatial downsampling is 2 ** (len(channel_mult) - 1),
    so 128x160 with [1, 1, 2, 4] gives z of 3x16x20.
    feature_norm: "group" (taming's GroupNorm) or "none". GroupNorm is invariant to each frame's scale,
      so on background-subtracted frames a faint and a hard press of one shape share a latent and
      free-space sensor noise is blown up to the size of a touch; "none" keeps the magnitude.
      The default is "none": on the 59-episode corpus at 2000 cpu-preset steps (BENCHMARKS.md "Policy")
      it gives both claims on held-out frames in 3 of 3 seeds, "group" in none; neither setting yet
      reconstructs unseen episodes better than a blank frame.
    """

    base_channels: int = 64
    channel_mult: tuple[int, ...] = (1, 1, 2, 4)
    res_blocks: int = 1
    latent_channels: int = 3
    use_vq: bool = True
    codebook_size: int = 1024
    vq_commitment: float = 0.25
    norm: TactileNormConfig = field(default_factory=TactileNormConfig)
    feature_norm: str = "none"

    def __post_init__(self):
        if self.feature_norm not in ("group", "none"):
            raise ConfigError(f"feature_norm must be group or none, got {self.feature_norm!r}")
        if len(self.channel_mult) < 1:
            raise ConfigError("channel_mult needs at least one entry")
        f = self.downsample
        if self.norm.height % f or self.norm.width % f:
            raise ConfigError(f"tactile size {self.norm.height}x{self.norm.width} is not divisible by the "
                              f"downsampling factor {f} of channel_mult {self.channel_mult}")

    @property
    def downsample(self) -> int:
        return 2 ** (len(self.channel_mult) - 1)

    @property
    def latent_shape(self) -> tuple[int, int, int]:
        return (self.latent_channels, self.norm.height // self.downsample, self.norm.width // self.downsample)


@dataclass(frozen=True)
class CMPConfig:
    """Cross-Modal Predictor: vision (+ previous action) -> mu, log-variance; event encoder + VQ on [mu, r].

    views: camera streams fed to the shared ResNet-18 trunk (features concatenated).
    resnet_width: channels of the first ResNet stage (64 in ResNet-18); stages double it.
    image_size: camera frames are resized to this square size.
    event_*: event encoder (REFERENCE.md: conv 3x3 to 64, 3 residual blocks GN8 GELU, 1x1, max pool).
    vq_*: vector-quantize-pytorch settings. rotation_trick False = the plain straight-through estimator
      the paper assumes (the library's default is ON). vq_dead_code_ratio: codes whose EMA cluster size
      falls below this ratio of the mean cluster size are re-initialised from the batch.
    """

    tactile: TactileAEConfig = field(default_factory=TactileAEConfig)
    views: tuple[str, ...] = ("wrist",)
    image_size: int = 96
    resnet_width: int = 64
    action_dim: int = 7
    action_embed: int = 128
    fusion_width: int = 256
    fusion_depth: int = 3
    dropout: float = 0.1
    event_channels: int = 64
    event_blocks: int = 3
    primitive_dim: int = 64
    codebook_size: int = 64
    codebook_dim: int = 8
    vq_decay: float = 0.99
    vq_commitment: float = 0.25
    vq_dead_code_ratio: float = 0.1
    rotation_trick: bool = False
    film_channels: int = 64
    logvar_min: float = -12.0
    logvar_max: float = 6.0

    def __post_init__(self):
        for v in self.views:
            if v not in CAMERA_VIEWS:
                raise ConfigError(f"unknown view {v!r}; use base, side, wrist")
        if not self.views:
            raise ConfigError("CMP needs at least one camera view")
        if self.event_channels % 8 or self.film_channels % 8:
            raise ConfigError("event_channels and film_channels must be multiples of 8 (GroupNorm 8)")
        if not 0.0 <= self.vq_dead_code_ratio < 1.0:
            raise ConfigError(f"vq_dead_code_ratio must be in [0, 1), got {self.vq_dead_code_ratio}")


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings shared by both trainers.

    lambda_pred: weight of the prediction NLL in L_rec + lambda_p L_pred + L_vq.
    var_weight: weight of the log-variance term inside the Gaussian NLL
      0.5 * (mse * exp(-s) + var_weight * s); its optimum is exp(s) = mse / var_weight.
    ae_weight: weight of the tactile AE's own reconstruction loss when the CMP trains the AE jointly
      (no --tactile-ae checkpoint given).
    image_shift_px: random-shift augmentation of the camera images during CMP training (policy.common.augment),
      in pixels each way; 0 = off.
    """

    steps: int = 2000
    batch_size: int = 32
    lr: float = 3e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    grad_clip: float = 1.0
    seed: int = 0
    lambda_pred: float = 1.0
    var_weight: float = 1.0
    ae_weight: float = 1.0
    eval_every: int = 250
    save_every: int = 250
    log_every: int = 50
    eval_frames: int = 2048
    num_threads: int = 1  # torch intra-op threads; 0 = torch default (oversubscribes a shared 2-core box badly)
    image_shift_px: int = 0

    def __post_init__(self):
        if self.steps < 0 or self.batch_size < 1:
            raise ConfigError("steps must be >= 0 and batch_size >= 1")
        if self.lr <= 0:
            raise ConfigError(f"lr must be positive, got {self.lr}")
        if self.image_shift_px < 0:
            raise ConfigError(f"image_shift_px must be >= 0, got {self.image_shift_px}")


_NESTED = {("TactileAEConfig", "norm"): TactileNormConfig, ("CMPConfig", "tactile"): TactileAEConfig}


def to_dict(cfg) -> dict[str, Any]:
    return to_plain(cfg)


def from_dict(cls, data: dict):
    return _build(cls, data)


# Presets. `paper`: the authors' sizes. `smoke`: tiny, for tests (seconds on a CPU).
# `cpu`: in between, what the benchmarks and the claims check train on this 2-core machine.
def tactile_preset(name: str) -> TactileAEConfig:
    if name == "paper":
        return TactileAEConfig()
    if name == "cpu":
        # Half-resolution input (64x80), one downsampling level less: z keeps its 3x16x20 shape and a
        # training step costs ~4x less than 128x160 on this 2-core machine.
        return TactileAEConfig(base_channels=8, channel_mult=(1, 2, 4), codebook_size=256,
                               norm=TactileNormConfig(height=64, width=80))
    if name == "smoke":
        return TactileAEConfig(base_channels=8, channel_mult=(1, 2, 2), codebook_size=32,
                               norm=TactileNormConfig(height=32, width=40))
    raise ConfigError(f"unknown preset {name!r}; use smoke, cpu or paper")


def cmp_preset(name: str) -> CMPConfig:
    t = tactile_preset(name)
    if name == "paper":
        return CMPConfig(tactile=t, views=CAMERA_VIEWS, image_size=224)
    if name == "cpu":
        return CMPConfig(tactile=t, image_size=64, resnet_width=16, action_embed=64, fusion_width=128,
                         event_channels=32, primitive_dim=32, codebook_size=32, codebook_dim=8, film_channels=32)
    if name == "smoke":
        return CMPConfig(tactile=t, image_size=32, resnet_width=8, action_embed=16, fusion_width=32, fusion_depth=2,
                         event_channels=16, event_blocks=1, primitive_dim=16, codebook_size=16, codebook_dim=4,
                         film_channels=16)
    raise ConfigError(f"unknown preset {name!r}; use smoke, cpu or paper")


def train_preset(name: str) -> TrainConfig:
    if name == "smoke":
        return TrainConfig(steps=20, batch_size=8, warmup_steps=2, eval_every=10, save_every=10, log_every=5,
                           eval_frames=64)
    if name == "cpu":
        return TrainConfig(steps=600, batch_size=16, warmup_steps=50, eval_every=150, save_every=150,
                           log_every=25, eval_frames=512)
    if name == "paper":
        return TrainConfig()
    raise ConfigError(f"unknown preset {name!r}; use smoke, cpu or paper")


def replace(cfg, **kw):
    return dataclasses.replace(cfg, **kw)
