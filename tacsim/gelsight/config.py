"""GelSight Mini description as data: frozen dataclasses loaded from and saved to YAML.

A config is validated when it is built, so a malformed YAML fails on load with a message that names
the field, not later inside the optics.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from tacsim.plain import to_plain

DEFAULT_CONFIG_PATH = Path(__file__).parent / "configs" / "gelsight_mini.yaml"


class SensorConfigError(ValueError):
    """The sensor description is malformed (wrong field, type or range)."""


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise SensorConfigError(f"{name} must be a positive finite number, got {value!r}")


def _nonneg(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise SensorConfigError(f"{name} must be a non-negative finite number, got {value!r}")


# How PyBullet's gel contact follows the sensor's model: "foundation" (the default: the engine's
# summed normal force is fed back to the foundation's, docs/sensor.md "Gel mechanics"), "penalty" (a
# constant per-point stiffness whatever the contact's area: tacsim's physics before issue 17).
COMPLIANCE_MODES = ("foundation", "penalty")


@dataclass(frozen=True)
class GelConfig:
    thickness_mm: float = 4.0
    kernel_sigmas_mm: tuple[float, ...] = (0.25, 0.6, 1.2)
    kernel_weights: tuple[float, ...] = (0.5, 0.3, 0.2)
    # PyBullet's penalty on the gel link (N/m per contact point) and its damping (N s/m). With
    # compliance "foundation" they are the starting point that a feedback on each sensor read moves
    # (the damping with sqrt(stiffness), a constant damping ratio) until the engine's summed normal
    # force equals the foundation's below; with "penalty" they stay fixed (the engine ignores area).
    contact_stiffness_n_per_m: float = 20000.0
    contact_damping_n_s_per_m: float = 50.0
    compliance: str = "foundation"
    compliance_range_n_per_m: tuple[float, float] = (1000.0, 100000.0)
    friction: float = 1.0
    shear_stiffness_n_per_mm: float = 2.0
    # Elastic-foundation modulus E_c of the layer (MPa): pressure = E_c * indentation / thickness.
    foundation_modulus_mpa: float = 2.5

    def __post_init__(self) -> None:
        _positive("gel.thickness_mm", self.thickness_mm)
        if len(self.kernel_sigmas_mm) == 0 or len(self.kernel_sigmas_mm) != len(self.kernel_weights):
            raise SensorConfigError(
                "gel.kernel_sigmas_mm and gel.kernel_weights must be non-empty lists of equal length, "
                f"got {len(self.kernel_sigmas_mm)} and {len(self.kernel_weights)}")
        for s in self.kernel_sigmas_mm:
            _positive("gel.kernel_sigmas_mm[i]", s)
        for w in self.kernel_weights:
            _nonneg("gel.kernel_weights[i]", w)
        if abs(sum(self.kernel_weights) - 1.0) > 1e-6:
            raise SensorConfigError(f"gel.kernel_weights must sum to 1, got {sum(self.kernel_weights)}")
        _positive("gel.contact_stiffness_n_per_m", self.contact_stiffness_n_per_m)
        _nonneg("gel.contact_damping_n_s_per_m", self.contact_damping_n_s_per_m)
        if self.compliance not in COMPLIANCE_MODES:
            raise SensorConfigError(f"gel.compliance must be one of {', '.join(COMPLIANCE_MODES)}, "
                                    f"got {self.compliance!r}")
        if len(self.compliance_range_n_per_m) != 2:
            raise SensorConfigError("gel.compliance_range_n_per_m takes two numbers (lowest, highest N/m), "
                                    f"got {self.compliance_range_n_per_m!r}")
        lo, hi = self.compliance_range_n_per_m
        _positive("gel.compliance_range_n_per_m[0]", lo)
        _positive("gel.compliance_range_n_per_m[1]", hi)
        if lo > hi:
            raise SensorConfigError(f"gel.compliance_range_n_per_m must be (lowest, highest), got {lo}, {hi}")
        _nonneg("gel.friction", self.friction)
        _positive("gel.shear_stiffness_n_per_mm", self.shear_stiffness_n_per_mm)
        _positive("gel.foundation_modulus_mpa", self.foundation_modulus_mpa)


@dataclass(frozen=True)
class LedConfig:
    color: tuple[float, float, float]
    direction: tuple[float, float, float]

    def __post_init__(self) -> None:
        if len(self.color) != 3 or len(self.direction) != 3:
            raise SensorConfigError("optics.leds[i] needs color and direction of 3 numbers each")
        for c in self.color:
            _nonneg("optics.leds[i].color", c)
        if math.hypot(*self.direction) == 0:
            raise SensorConfigError("optics.leds[i].direction must be non-zero")


@dataclass(frozen=True)
class OpticsConfig:
    leds: tuple[LedConfig, ...] = (
        LedConfig((1.0, 0.15, 0.1), (-0.866, 0.5, 0.55)),
        LedConfig((0.1, 1.0, 0.2), (0.866, 0.5, 0.55)),
        LedConfig((0.15, 0.2, 1.0), (0.0, -1.0, 0.55)),
    )
    ambient: float = 0.25
    shading_gain: float = 180.0
    background_rgb: tuple[float, float, float] = (118.0, 122.0, 128.0)
    vignette: float = 0.18
    # Calibrated mode (issue 17): a real sensor's no-contact frame and slope-to-RGB table replace the
    # LEDs, ambient, gain and background above. A preset name (`taxim:gelsight_mini`, fitted from
    # the `taxim` package's real frames) or an .npz from `tacsim sensor calibrate` (a relative path
    # is read from the YAML's folder). None: the analytic LEDs.
    calibration: str | None = None
    # Multiplies the table's colour change (contrast); per-channel scale and a background offset are
    # the randomization's hooks; the blur (Gaussian sigma of the colour change, mm) defaults to the
    # calibration's fitted one.
    calibration_gain: float = 1.0
    calibration_channel_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    calibration_background_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    calibration_blur_mm: float | None = None

    def __post_init__(self) -> None:
        if self.calibration is not None and (not isinstance(self.calibration, str) or not self.calibration):
            raise SensorConfigError(f"optics.calibration must be a preset name or an .npz path, "
                                    f"got {self.calibration!r}")
        _nonneg("optics.calibration_gain", self.calibration_gain)
        if len(self.calibration_channel_scale) != 3 or len(self.calibration_background_offset) != 3:
            raise SensorConfigError("optics.calibration_channel_scale and calibration_background_offset take 3 "
                                    "numbers (R, G, B)")
        for c in self.calibration_channel_scale:
            _nonneg("optics.calibration_channel_scale[i]", c)
        if self.calibration_blur_mm is not None:
            _nonneg("optics.calibration_blur_mm", self.calibration_blur_mm)
        if len(self.leds) != 3:
            raise SensorConfigError(f"optics.leds must list exactly 3 LED groups (R, G, B), got {len(self.leds)}")
        _nonneg("optics.ambient", self.ambient)
        _nonneg("optics.shading_gain", self.shading_gain)
        if len(self.background_rgb) != 3 or not all(0 <= c <= 255 for c in self.background_rgb):
            raise SensorConfigError(f"optics.background_rgb must be 3 values in [0, 255], got {self.background_rgb!r}")
        if not 0 <= self.vignette < 1:
            raise SensorConfigError(f"optics.vignette must be in [0, 1), got {self.vignette!r}")


@dataclass(frozen=True)
class MarkerConfig:
    rows: int = 7
    cols: int = 9
    pitch_mm: float = 2.0
    dot_radius_mm: float = 0.25
    dot_rgb: tuple[float, float, float] = (25.0, 25.0, 30.0)
    bulge_gain: float = 0.6
    shear_spread_sigma_mm: float = 1.5
    grid_rotation_deg: float = 0.0
    grid_offset_mm: tuple[float, float] = (0.0, 0.0)
    # Manufacturing imperfection (randomization hooks): per-dot position jitter (Gaussian sigma), the
    # probability that a dot is missing from the gel (not drawn; its position is still reported, as
    # a tracker that interpolates would), and the seed of that layout.
    dot_jitter_mm: float = 0.0
    dot_dropout: float = 0.0
    layout_seed: int = 0

    def __post_init__(self) -> None:
        _nonneg("markers.dot_jitter_mm", self.dot_jitter_mm)
        if not 0 <= self.dot_dropout < 1:
            raise SensorConfigError(f"markers.dot_dropout must be in [0, 1), got {self.dot_dropout!r}")
        for name in ("rows", "cols"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise SensorConfigError(f"markers.{name} must be a non-negative integer, got {v!r}")
        _positive("markers.pitch_mm", self.pitch_mm)
        _positive("markers.dot_radius_mm", self.dot_radius_mm)
        if self.dot_radius_mm * 2 >= self.pitch_mm:
            raise SensorConfigError(
                f"markers.dot_radius_mm ({self.dot_radius_mm}) must be below half the pitch ({self.pitch_mm})")
        _nonneg("markers.bulge_gain", self.bulge_gain)
        _positive("markers.shear_spread_sigma_mm", self.shear_spread_sigma_mm)
        if len(self.grid_offset_mm) != 2:
            raise SensorConfigError("markers.grid_offset_mm must be two numbers (x, y)")


@dataclass(frozen=True)
class NoiseConfig:
    pixel_sigma: float = 1.5
    bank_size: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        _nonneg("noise.pixel_sigma", self.pixel_sigma)
        if not isinstance(self.bank_size, int) or self.bank_size < 1:
            raise SensorConfigError(f"noise.bank_size must be a positive integer, got {self.bank_size!r}")


@dataclass(frozen=True)
class SensorConfig:
    """A GelSight-type sensor. Image axes: x to the right (width), y down (height).

    ``SensorConfig()`` is a building block, not "the default sensor": its field defaults are the
    shipped YAML's numbers with ``optics.calibration`` None, i.e. the *analytic* variant of the
    shipped sensor (a test keeps the two in step). The default sensor of a run is the shipped YAML
    (calibrated optics), and every entry point gets it from ``resolve_sensor_config`` (press, demo,
    envs, factory, eval, benches). The dataclass default stays analytic on purpose: the optics'
    unit and golden-image tests and the analytic benchmark rows build it without the `taxim` package
    and without a calibration fit; one home for the run's default (the YAML) is the resolver's.
    """

    name: str = "gelsight_mini"
    width_px: int = 320
    height_px: int = 240
    mm_per_px: float = 0.0634
    gel: GelConfig = field(default_factory=GelConfig)
    optics: OpticsConfig = field(default_factory=OpticsConfig)
    markers: MarkerConfig = field(default_factory=MarkerConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    depth_render_scale: float = 0.5

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                raise SensorConfigError(f"{name} must be a positive integer (pixels), got {v!r}")
        _positive("mm_per_px", self.mm_per_px)
        if not 0 < self.depth_render_scale <= 1:
            raise SensorConfigError(f"depth_render_scale must be in (0, 1], got {self.depth_render_scale!r}")

    @property
    def size_mm(self) -> tuple[float, float]:
        """Field of view (width, height) in mm."""
        return self.width_px * self.mm_per_px, self.height_px * self.mm_per_px

    def replace(self, **changes: Any) -> "SensorConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return to_plain(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "SensorConfig":
        return _from_plain(cls, data, "")

    def save_yaml(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))


def load_sensor_config(path: str | Path | None = None) -> SensorConfig:
    """Load a sensor YAML (default: the GelSight Mini shipped with tacsim), reading the file each call;
    a run's entry point uses ``resolve_sensor_config`` instead (the shipped YAML read once).

    Raises:
        FileNotFoundError: the file does not exist.
        SensorConfigError: the YAML does not parse or does not describe a valid sensor.
    """
    path = Path(path) if path is not None else DEFAULT_CONFIG_PATH
    if not path.is_file():
        raise FileNotFoundError(f"sensor config {path} not found; pass a YAML like {DEFAULT_CONFIG_PATH}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SensorConfigError(f"sensor config {path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise SensorConfigError(f"sensor config {path} must be a mapping of fields, got {type(data).__name__}")
    try:
        cfg = SensorConfig.from_dict(data)
    except SensorConfigError as exc:
        raise SensorConfigError(f"sensor config {path}: {exc}") from None
    calib = cfg.optics.calibration
    if calib is not None and ":" not in calib and not Path(calib).is_absolute():
        # A calibration file beside the YAML travels with it.
        cfg = cfg.replace(optics=dataclasses.replace(cfg.optics, calibration=str(path.parent / calib)))
    return cfg


@functools.lru_cache(maxsize=1)
def _shipped_sensor_config() -> SensorConfig:
    return load_sensor_config(DEFAULT_CONFIG_PATH)


def resolve_sensor_config(sensor: "SensorConfig | str | Path | None" = None) -> SensorConfig:
    """The sensor config for this run: the one place that says which sensor "no sensor given" means.

    Args:
        sensor: None for the shipped GelSight Mini (``DEFAULT_CONFIG_PATH``: calibrated optics), a
            sensor YAML's path (loaded), or a ``SensorConfig`` (returned as it is).

    Returns:
        The resolved config. The shipped YAML is read once per process (the config is frozen, so
        every caller may share it); a path naming it gives that same object. Entry points call this
        once and pass the object down (PressConfig, TacsimEnv(sensor_config=...), the factory's and
        the eval's plans) instead of reading the YAML again.

    Raises:
        FileNotFoundError, SensorConfigError: as ``load_sensor_config``.
    """
    if isinstance(sensor, SensorConfig):
        return sensor
    if sensor is None or Path(sensor).expanduser().resolve() == DEFAULT_CONFIG_PATH.resolve():
        return _shipped_sensor_config()
    return load_sensor_config(sensor)


def sensor_yaml_option(path: "str | Path | None") -> str | None:
    """A ``--sensor`` YAML as a command's config stores it: an absolute path, or None for the shipped
    one (named explicitly or not), so two spellings of one sensor are one command. Not loaded here."""
    if path is None:
        return None
    p = Path(path).expanduser().resolve()
    return None if p == DEFAULT_CONFIG_PATH.resolve() else str(p)


def sensor_model_id(cfg: SensorConfig | None = None) -> str:
    """A short fingerprint of the sensor model that made a dataset or that a policy was trained on:
    every field of the (nominal, unscaled) config plus, for a calibration, where it comes from (the
    `taxim` package's version for a preset, the file's bytes for an .npz). Two ids differ whenever the
    touch images could, or the gel's physics (`gel.compliance` and its range are fields), so a corpus
    is not resumed, nor a policy evaluated, with another sensor model."""
    import hashlib
    import json

    cfg = resolve_sensor_config(cfg)
    calib = cfg.optics.calibration
    source = None
    if calib is not None and ":" in calib:
        from assets.versions import package_versions

        taxim = package_versions(["taxim"])["taxim"]
        source = "taxim missing" if taxim is None else f"taxim {taxim}"
    elif calib is not None and Path(calib).is_file():
        from assets.files import sha256_file

        source = sha256_file(calib)
    text = json.dumps({"config": cfg.to_dict(), "calibration_source": source}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_NESTED = {"gel": GelConfig, "optics": OpticsConfig, "markers": MarkerConfig, "noise": NoiseConfig}


def _from_plain(cls: type, data: dict[str, Any], prefix: str) -> Any:
    if not isinstance(data, dict):
        raise SensorConfigError(f"{prefix.rstrip('.') or 'config'} must be a mapping, got {data!r}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise SensorConfigError(f"unknown field(s) {', '.join(prefix + u for u in unknown)}; "
                                f"known: {', '.join(known)}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        if cls is SensorConfig and name in _NESTED:
            kwargs[name] = _from_plain(_NESTED[name], value, f"{name}.")
        elif cls is OpticsConfig and name == "leds":
            if not isinstance(value, list):
                raise SensorConfigError("optics.leds must be a list of {color, direction}")
            kwargs[name] = tuple(_from_plain(LedConfig, v, "optics.leds[i].") for v in value)
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    for name, value in kwargs.items():
        if isinstance(value, tuple) and any(isinstance(v, str) for v in value):
            raise SensorConfigError(f"{prefix}{name} must hold numbers, got {list(value)!r}")
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise SensorConfigError(f"{prefix.rstrip('.') or 'config'}: {exc}") from None


def scaled_sensor_config(cfg: SensorConfig, scale: float) -> SensorConfig:
    """A sensor config with its image scaled by `scale` (tasks.env.EnvConfig.tactile_scale), the field of view
    kept and the depth render kept at least as fine as the image's own pixels. Here, not in tasks.env, so that
    what reads a corpus's sensor (retouch, the factory's episode records) need not import the tasks."""
    if scale == 1.0:
        return cfg
    w, h = max(8, round(cfg.width_px * scale)), max(6, round(cfg.height_px * scale))
    return cfg.replace(width_px=w, height_px=h, mm_per_px=cfg.mm_per_px * cfg.width_px / w,
                       depth_render_scale=min(1.0, cfg.depth_render_scale / scale))
