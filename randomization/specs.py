"""Randomization specs: frozen dataclasses with explicit ranges, YAML in and out, named presets.

Two families:
- perturbations (the paper's robustness tests): initial grasp offset, dynamic target displacement,
  surface height change;
- domain randomization: visual, physical and tactile-sensor parameters.

Ranges are (low, high) tuples in the units their names carry; a sampler draws uniformly in them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from tacsim.plain import to_plain

PERTURBATIONS = ("grasp", "target", "height")
DR_GROUPS = ("visual", "physics", "tactile")


class SpecError(ValueError):
    """A randomization spec is malformed."""


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _range(name: str, r) -> None:
    if not (isinstance(r, tuple) and len(r) == 2 and all(_number(v) for v in r)):
        raise SpecError(f"{name} must be a (low, high) pair of finite numbers, got {r!r}")
    if r[0] > r[1]:
        raise SpecError(f"{name}: low {r[0]} is above high {r[1]}; write the range as (low, high)")


def bounded(default, low: float | None = None, high: float | None = None, open_low: bool = False):
    """A spec field whose values (a range's both ends, or a scalar) must lie in [low, high].

    open_low: the value must be strictly above `low` (scales and clearances: 0 is not physical).
    """
    return field(default=default, metadata={"low": low, "high": high, "open_low": open_low})


def _check_bounds(name: str, values, meta) -> None:
    low, high, open_low = meta.get("low"), meta.get("high"), meta.get("open_low", False)
    for v in values:
        if low is not None and (v <= low if open_low else v < low):
            raise SpecError(f"{name} = {v} is not physical: it must be {'>' if open_low else '>='} {low}"
                            + (f" (and <= {high})" if high is not None else ""))
        if high is not None and v > high:
            raise SpecError(f"{name} = {v} is not physical: it must be <= {high}"
                            + (f" (and {'>' if open_low else '>='} {low})" if low is not None else ""))


class _Spec:
    """Validation of every field at construction (so at YAML load, before any folder is made):
    each tuple field is an ordered (low, high) pair of finite numbers, each scalar a finite number,
    and both lie within the field's physical bounds (`bounded`)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            name = f"{type(self).__name__}.{f.name}"
            if isinstance(v, list):
                v = tuple(v)
                object.__setattr__(self, f.name, v)
            if isinstance(f.default, tuple):
                _range(name, v)
                _check_bounds(name, v, f.metadata)
            elif isinstance(f.default, bool):
                if not isinstance(v, bool):
                    raise SpecError(f"{name} must be true or false, got {v!r}")
            elif _number(f.default):
                if not _number(v):
                    raise SpecError(f"{name} must be a finite number, got {v!r}")
                _check_bounds(name, (v,), f.metadata)


@dataclass(frozen=True)
class GraspPerturbation(_Spec):
    """Offset of the object in the hand at the start (paper: +-5 mm translation, +-10 deg rotation).
    Translation in the gripper's closing plane (x, y of the object frame), rotation about its axis."""

    translation_mm: tuple[float, float] = bounded((-5.0, 5.0), -50.0, 50.0)
    rotation_deg: tuple[float, float] = bounded((-10.0, 10.0), -90.0, 90.0)


@dataclass(frozen=True)
class TargetDisplacement(_Spec):
    """The target moves once, at a random moment, by a distance in the table plane (paper: 3-5 cm)."""

    distance_mm: tuple[float, float] = bounded((30.0, 50.0), 0.0, 300.0)
    # When, as a fraction of the expert's nominal episode length.
    time_fraction_range: tuple[float, float] = bounded((0.2, 0.5), 0.0, 1.0)


@dataclass(frozen=True)
class HeightChange(_Spec):
    """The work surface is raised or lowered (paper: +2 cm and -2 cm)."""

    delta_mm: tuple[float, float] = bounded((-20.0, 20.0), -100.0, 100.0)
    # Only the extremes, as in the paper's +-2 cm trials, unless False (then uniform in delta_mm).
    extremes_only: bool = True


@dataclass(frozen=True)
class VisualDR(_Spec):
    light_direction_jitter_deg: tuple[float, float] = bounded((0.0, 25.0), 0.0, 90.0)
    light_intensity_scale: tuple[float, float] = bounded((0.6, 1.4), 0.0, open_low=True)
    light_color_jitter: float = bounded(0.15, 0.0, 1.0)         # per channel, multiplicative +-
    object_color_jitter: float = bounded(0.25, 0.0, 1.0)        # per channel, additive +- on [0, 1] colours
    table_color_jitter: float = bounded(0.25, 0.0, 1.0)
    background_color_jitter: float = bounded(0.25, 0.0, 1.0)
    camera_position_jitter_mm: tuple[float, float] = bounded((0.0, 10.0), 0.0)
    camera_rotation_jitter_deg: tuple[float, float] = bounded((0.0, 2.0), 0.0, 45.0)


@dataclass(frozen=True)
class PhysicsDR(_Spec):
    friction_scale: tuple[float, float] = bounded((0.6, 1.4), 0.0, open_low=True)
    mass_scale: tuple[float, float] = bounded((0.7, 1.3), 0.0, open_low=True)
    damping_scale: tuple[float, float] = bounded((0.5, 1.5), 0.0)
    # A fit's radial gap: 0 or less would make the part and the hole overlap.
    clearance_mm: tuple[float, float] = bounded((0.2, 0.5), 0.0, open_low=True)


@dataclass(frozen=True)
class TactileDR(_Spec):
    """Sensor randomization (cf. ManiSkill-ViTac's marker randomization, TacSL's colour jitter)."""

    gel_stiffness_scale: tuple[float, float] = bounded((0.7, 1.4), 0.0, open_low=True)
    led_intensity_scale: tuple[float, float] = bounded((0.8, 1.2), 0.0)
    led_color_jitter: float = bounded(0.1, 0.0, 1.0)
    background_jitter: float = bounded(12.0, 0.0, 255.0)       # digital numbers, per channel
    marker_pitch_mm: tuple[float, float] = bounded((1.8, 2.2), 0.0, open_low=True)
    grid_rotation_deg: tuple[float, float] = bounded((-5.0, 5.0), -180.0, 180.0)
    grid_translation_mm: tuple[float, float] = bounded((-0.5, 0.5), -20.0, 20.0)
    dot_jitter_mm: tuple[float, float] = bounded((0.0, 0.1), 0.0)
    dot_dropout: tuple[float, float] = bounded((0.0, 0.05), 0.0, 1.0)   # probability a dot is lost
    pixel_noise: tuple[float, float] = bounded((0.5, 3.0), 0.0, 255.0)  # sigma, digital numbers


@dataclass(frozen=True)
class RandomizationSpec:
    """What to randomize and how: `perturb` and `dr` name the active groups."""

    perturb: tuple[str, ...] = ()
    dr: tuple[str, ...] = ()
    grasp: GraspPerturbation = field(default_factory=GraspPerturbation)
    target: TargetDisplacement = field(default_factory=TargetDisplacement)
    height: HeightChange = field(default_factory=HeightChange)
    visual: VisualDR = field(default_factory=VisualDR)
    physics: PhysicsDR = field(default_factory=PhysicsDR)
    tactile: TactileDR = field(default_factory=TactileDR)

    def __post_init__(self) -> None:
        object.__setattr__(self, "perturb", tuple(self.perturb))
        object.__setattr__(self, "dr", tuple(self.dr))
        for p in self.perturb:
            if p not in PERTURBATIONS:
                raise SpecError(f"unknown perturbation {p!r}; choose from {', '.join(PERTURBATIONS)}")
        for d in self.dr:
            if d not in DR_GROUPS:
                raise SpecError(f"unknown randomization group {d!r}; choose from {', '.join(DR_GROUPS)}")

    def to_dict(self) -> dict[str, Any]:
        return to_plain(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RandomizationSpec":
        if not isinstance(data, dict):
            raise SpecError(f"a randomization spec is a mapping, got {type(data).__name__}")
        nested = {f.name: f.type for f in fields(cls)}
        kw = {}
        for k, v in data.items():
            if k not in nested:
                raise SpecError(f"unknown field {k!r} in randomization spec; known: {', '.join(nested)}")
            sub = {"grasp": GraspPerturbation, "target": TargetDisplacement, "height": HeightChange,
                   "visual": VisualDR, "physics": PhysicsDR, "tactile": TactileDR}.get(k)
            if sub is not None:
                if not isinstance(v, dict):
                    raise SpecError(f"{k} must be a mapping of its fields, got {v!r}")
                known = {f.name for f in fields(sub)}
                bad = set(v) - known
                if bad:
                    raise SpecError(f"unknown field(s) {', '.join(sorted(bad))} in {k}; known: {', '.join(sorted(known))}")
                kw[k] = sub(**{kk: tuple(vv) if isinstance(vv, list) else vv for kk, vv in v.items()})
            else:
                kw[k] = tuple(v) if isinstance(v, (list, tuple)) else (v,)
        return cls(**kw)

    def save_yaml(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))

    @classmethod
    def load_yaml(cls, path: str | Path) -> "RandomizationSpec":
        try:
            data = yaml.safe_load(Path(path).read_text())
        except yaml.YAMLError as exc:
            raise SpecError(f"{path} is not valid YAML: {exc}") from None
        return cls.from_dict(data)

    def replace(self, **kw) -> "RandomizationSpec":
        return dataclasses.replace(self, **kw)


PRESETS: dict[str, RandomizationSpec] = {
    "none": RandomizationSpec(),
    "dr": RandomizationSpec(dr=DR_GROUPS),
    "paper-grasp": RandomizationSpec(perturb=("grasp",)),
    "paper-target": RandomizationSpec(perturb=("target",)),
    "paper-height": RandomizationSpec(perturb=("height",)),
    "full": RandomizationSpec(perturb=PERTURBATIONS, dr=DR_GROUPS),
}


def load_spec(name_or_path: str | Path) -> RandomizationSpec:
    """A named preset (`full`, `paper-grasp`, ...) or a YAML file, validated completely.

    Raises:
        SpecError: neither a preset nor a file, or the file's spec is malformed (the message names the field).
    """
    text = str(name_or_path)
    if text in PRESETS:
        return PRESETS[text]
    path = Path(text)
    if not path.is_file():
        raise SpecError(f"--spec {text!r} is neither a preset ({', '.join(PRESETS)}) nor a YAML file")
    return RandomizationSpec.load_yaml(path)


def parse_groups(text: str | None, allowed: tuple[str, ...], what: str) -> tuple[str, ...]:
    """'grasp,target' -> ('grasp', 'target'), with a clear error for unknown names."""
    if not text:
        return ()
    out = tuple(t.strip() for t in text.split(",") if t.strip())
    for t in out:
        if t not in allowed:
            raise SpecError(f"unknown {what} {t!r}; choose from {', '.join(allowed)}")
        if out.count(t) > 1:
            raise SpecError(f"{what} {t!r} is named twice in {text!r}; name each once")
    return out
