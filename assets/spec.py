"""Types shared by the generators and the builder.

A generator turns a frozen parameter dataclass (millimetres) into an ``AssetGeometry``: one or more
links, each with visual pieces (closed shells with a colour and a share of the mass), analytic convex
collision hulls, and meshes to be decomposed by CoACD. Geometry is in millimetres in the *asset
frame* (documented per asset); the builder converts to metres and moves each link frame to the
link's centre of mass (see ``build.py`` for why).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .errors import AssetParameterError


@dataclass(frozen=True)
class CoacdSettings:
    """Settings passed to ``coacd.run_coacd`` (see the CoACD README for their meaning).

    ``threshold`` is CoACD's concavity bound, relative to the mesh's bounding-box diagonal;
    ``max_convex_hull`` caps the part count (CoACD merges parts to meet it), which is what bounds the
    hull counts documented per asset.
    """

    threshold: float = 0.05
    max_convex_hull: int = 8
    preprocess_mode: str = "auto"
    preprocess_resolution: int = 40
    resolution: int = 1000
    mcts_nodes: int = 20
    mcts_iterations: int = 60
    mcts_max_depth: int = 2
    max_ch_vertex: int = 128
    seed: int = 0

    def __post_init__(self) -> None:
        check(self, "threshold", 0.0 < self.threshold <= 1.0, "must be in (0, 1]")
        check(self, "max_convex_hull", self.max_convex_hull >= 1, "must be >= 1")
        check(self, "preprocess_mode", self.preprocess_mode in ("auto", "on", "off"),
              "must be 'auto', 'on' or 'off'")
        for name in ("preprocess_resolution", "resolution", "mcts_nodes", "mcts_iterations",
                     "mcts_max_depth", "max_ch_vertex"):
            check(self, name, getattr(self, name) >= 1, "must be >= 1")


@dataclass
class VisualPiece:
    """A closed shell rendered with one colour. ``mass_g`` is its share of the link's mass."""

    name: str
    mesh: Any  # trimesh.Trimesh, mm, asset frame
    rgba: tuple[float, float, float, float]
    mass_g: float


@dataclass
class CoacdJob:
    """A closed mesh the builder decomposes with CoACD; its parts join the link's collision hulls."""

    label: str
    mesh: Any  # trimesh.Trimesh, mm, asset frame
    settings: CoacdSettings


@dataclass(frozen=True)
class Box:
    """A collision box written as a URDF ``<box>`` primitive: centre and half extents (mm) and a
    rotation (3x3, box axes in the asset frame)."""

    center_mm: tuple[float, float, float]
    half_mm: tuple[float, float, float]
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def mesh(self) -> Any:
        import numpy as np
        import trimesh

        m = trimesh.creation.box(extents=2 * np.asarray(self.half_mm, float))
        t = np.eye(4)
        t[:3, :3] = np.asarray(self.rotation, float)
        t[:3, 3] = self.center_mm
        m.apply_transform(t)
        return m


@dataclass
class LinkGeometry:
    """One rigid link. Child links hang from ``parent`` by a fixed joint (geometry stays in the asset frame).

    Collision is either convex ``hulls`` (+ ``coacd`` parts), written as one multi-object OBJ, or
    ``boxes``, written as URDF box primitives. Child links must use boxes: PyBullet can zero the
    collision margin of OBJ hulls only on a body's base, while a box primitive keeps its exact
    faces whatever the margin (Bullet subtracts the margin inside the box).
    """

    name: str
    visuals: list[VisualPiece]
    hulls: list[Any] = field(default_factory=list)  # analytic convex trimesh parts, mm
    coacd: list[CoacdJob] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    parent: str | None = None
    decomposition: str = ""  # one line: which path (analytic / CoACD) and why
    mass_g: float | None = None  # only for links without visuals (mass spread over the hulls)


@dataclass
class AssetGeometry:
    """What a generator returns.

    ``facts`` is JSON-serialisable (mm, degrees): named frames, clearances, dimensions, anything a
    task needs. ``expected_extents_mm`` is the visual bounding box the parameters imply; the check
    compares the generated mesh against it (plausible size).
    """

    links: list[LinkGeometry]
    facts: dict[str, Any]
    expected_extents_mm: tuple[float, float, float]
    frame_doc: str = ""


@dataclass(frozen=True)
class AssetSpec:
    """Registry entry: how to make one named asset."""

    name: str
    params_cls: type
    generate: Callable[[Any], AssetGeometry]
    description: str
    hull_bounds: Callable[[Any], tuple[int, int]]  # params -> documented (min, max) hull count
    family: str
    generator_version: int
    counterpart: str | None = None  # the other half of an insertion pair, if any
    measure: Callable[[Any], dict[str, Any]] | None = None  # params -> measured facts (clearances)


# ----------------------------------------------------------------------------------- validation


def check(obj: Any, name: str, ok: bool, rule: str) -> None:
    """Raise ``AssetParameterError`` naming ``type(obj).name`` unless ``ok``."""
    if not ok:
        value = getattr(obj, name, None)
        raise AssetParameterError(f"{type(obj).__name__}.{name}={value!r}: {rule}")


def check_positive(obj: Any, *names: str) -> None:
    """Every named field must be a finite number > 0."""
    for name in names:
        v = getattr(obj, name)
        check(obj, name, isinstance(v, (int, float)) and math.isfinite(v) and v > 0,
              "must be a finite number > 0 (millimetres unless the name says otherwise)")


def check_int_range(obj: Any, name: str, lo: int, hi: int) -> None:
    v = getattr(obj, name)
    check(obj, name, isinstance(v, int) and lo <= v <= hi, f"must be an integer in [{lo}, {hi}]")


def params_to_dict(params: Any) -> dict[str, Any]:
    """JSON-friendly dict of a (possibly nested) params dataclass."""
    return dataclasses.asdict(params)


def params_from_overrides(params_cls: type, overrides: dict[str, str]) -> Any:
    """Build ``params_cls`` from defaults plus string overrides (``KEY=VALUE`` on the CLI)."""
    fields = {f.name: f for f in dataclasses.fields(params_cls)}
    defaults = params_cls()
    kwargs: dict[str, Any] = {}
    for key, text in overrides.items():
        if key not in fields:
            raise AssetParameterError(
                f"{params_cls.__name__} has no parameter {key!r}; known: {', '.join(sorted(fields))}")
        current = getattr(defaults, key)
        try:
            if isinstance(current, bool):
                value: Any = text.lower() in ("1", "true", "yes", "on")
            elif isinstance(current, int):
                value = int(text)
            elif isinstance(current, float):
                value = float(text)
            elif isinstance(current, str):
                value = text
            else:
                raise AssetParameterError(f"{params_cls.__name__}.{key} cannot be set from the command line")
        except ValueError as exc:
            raise AssetParameterError(f"{params_cls.__name__}.{key}={text!r}: {exc}") from None
        kwargs[key] = value
    return dataclasses.replace(defaults, **kwargs)


def rgba(hex_or_tuple: str | tuple, alpha: float = 1.0) -> tuple[float, float, float, float]:
    if isinstance(hex_or_tuple, str):
        h = hex_or_tuple.lstrip("#")
        return (int(h[0:2], 16) / 255, int(h[2:4], 16) / 255, int(h[4:6], 16) / 255, alpha)
    return tuple(float(x) for x in hex_or_tuple)  # type: ignore[return-value]


def as_list(v: np.ndarray | tuple | list) -> list[float]:
    return [float(x) for x in np.asarray(v, float).ravel()]
