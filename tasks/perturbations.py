"""The paper's perturbations, applied in the scene from a draw (``reset(options={"randomization": values})``).

``values`` is ``randomization.sampling.EpisodeDraw.values``; three keys matter here:

* ``grasp = {"offset_mm": [a, b], "rotation_deg": r}``: the held object's pose in the hand. ``a`` is
  along the jaw (tcp x), ``b`` along the fingers (tcp z; the closing axis, tcp y, is fixed by the
  fingers), ``r`` a tilt about the closing axis (the pivot a two-finger grasp allows). These
  replace the task's own nominal jaw offset and tilt, and shift its nominal grasp depth (the middle
  of its range). A task whose geometry cannot take the full range clips them to its
  ``grasp_limits`` (jaw mm, fingers mm, tilt deg); ``Task.applied_perturbations`` keeps the values
  really used.
* ``target = {"displacement_mm": [dx, dy], "time_fraction": f, ...}``: the target (and what
  carries it) jumps once by (dx, dy) in the table plane after control step ``round(f * N)``, with N the
  task's ``nominal_episode_steps`` (about its expert's typical episode length; at least step 1).
* ``height = {"delta_mm": d}``: the target (and what it sits on) is ``d`` higher at reset; a lowered
  target takes the table down with it (so the table never fills its hole). The episode's start
  pose is still planned for the nominal height: the robot does not know.

A task lists what it can apply in ``perturbations``; a requested perturbation the task cannot apply
is ignored and *not* listed in ``Task.applied_randomization`` (``perturb.grasp``, ``perturb.target``,
``perturb.height``), so a dataset records exactly what happened.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NAMES = ("grasp", "target", "height")


@dataclass(frozen=True)
class Requested:
    """The perturbation part of a draw, validated."""

    grasp: tuple[float, float, float] | None = None       # (along jaw mm, along fingers mm, tilt deg)
    target: tuple[float, float, float] | None = None      # (dx mm, dy mm, time fraction)
    height_mm: float | None = None

    @classmethod
    def from_options(cls, options: dict | None) -> "Requested":
        values = (options or {}).get("randomization") or {}
        if not isinstance(values, dict):
            raise ValueError(f"options['randomization'] must be a mapping, got {type(values).__name__}")
        g = t = h = None
        if values.get("grasp") is not None:
            v = values["grasp"]
            off = [float(x) for x in v.get("offset_mm", (0.0, 0.0))]
            if len(off) != 2:
                raise ValueError(f"grasp.offset_mm must have 2 values, got {off!r}")
            g = (off[0], off[1], float(v.get("rotation_deg", 0.0)))
        if values.get("target") is not None:
            v = values["target"]
            d = [float(x) for x in v["displacement_mm"]]
            if len(d) != 2:
                raise ValueError(f"target.displacement_mm must have 2 values, got {d!r}")
            f = float(v.get("time_fraction", 0.3))
            if not 0.0 <= f <= 1.0:
                raise ValueError(f"target.time_fraction must be in [0, 1], got {f!r}")
            t = (d[0], d[1], f)
        if values.get("height") is not None:
            h = float(values["height"]["delta_mm"])
        for x in (*(g or ()), *(t or ()), *((h,) if h is not None else ())):
            if not math.isfinite(x):
                raise ValueError(f"perturbation values must be finite, got {values!r}")
        return cls(grasp=g, target=t, height_mm=h)


def grasp_in_tcp(nominal_dx: float, nominal_dz: float, nominal_tilt: float, depth_range: tuple[float, float],
                 requested: tuple[float, float, float] | None, limits: tuple[float, float, float]):
    """(dx m, dz m, tilt rad, applied-or-None): the grasp offsets, with the requested perturbation
    (clipped to ``limits`` = (jaw mm, fingers mm, tilt deg)) replacing the nominal ones."""
    if requested is None:
        return nominal_dx, nominal_dz, nominal_tilt, None
    a, b, r = (float(np.clip(v, -lim, lim)) for v, lim in zip(requested, limits))
    mid = 0.5 * (depth_range[0] + depth_range[1])
    applied = {"offset_mm": [a, b], "rotation_deg": r, "requested": list(requested)}
    return a / 1000.0, mid + b / 1000.0, math.radians(r), applied
