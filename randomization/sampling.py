"""Seeded draws: every episode's randomness comes from SeedSequence(global seed, task, episode).

So results do not depend on worker count or order, and the draw is stored with the episode.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from randomization.specs import RandomizationSpec


def task_key(task: str) -> int:
    """A stable integer for a task id (Python's hash() is salted per process)."""
    return zlib.crc32(task.encode())


def episode_seed_sequence(global_seed: int, task: str, episode_index: int) -> np.random.SeedSequence:
    if global_seed < 0 or episode_index < 0:
        raise ValueError(f"seed and episode index must be >= 0, got {global_seed}, {episode_index}")
    return np.random.SeedSequence([int(global_seed), task_key(task), int(episode_index)])


@dataclass(frozen=True)
class EpisodeDraw:
    """Sampled values for one episode (JSON-serialisable) and the seed for the episode's own rng."""

    task: str
    episode_index: int
    global_seed: int
    env_seed: int
    values: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {"task": self.task, "episode_index": self.episode_index, "global_seed": self.global_seed,
                "env_seed": self.env_seed, "values": self.values}


def _u(rng, r) -> float:
    return float(rng.uniform(r[0], r[1]))


def _unit(rng) -> list[float]:
    v = rng.normal(size=3)
    return (v / np.linalg.norm(v)).tolist()


def draw_episode(spec: RandomizationSpec, global_seed: int, task: str, episode_index: int) -> EpisodeDraw:
    """Sample every active group. Each group gets its own child stream, so turning one group on
    does not change what the others draw."""
    ss = episode_seed_sequence(global_seed, task, episode_index)
    env_ss, *group_ss = ss.spawn(7)
    streams = dict(zip(("grasp", "target", "height", "visual", "physics", "tactile"), group_ss))
    rng = {k: np.random.default_rng(s) for k, s in streams.items()}
    v: dict[str, Any] = {}
    if "grasp" in spec.perturb:
        g, r = spec.grasp, rng["grasp"]
        ang = r.uniform(0, 2 * math.pi)
        mag = _u(r, (0.0, max(abs(g.translation_mm[0]), abs(g.translation_mm[1]))))
        v["grasp"] = {"offset_mm": [mag * math.cos(ang), mag * math.sin(ang)], "rotation_deg": _u(r, g.rotation_deg)}
    if "target" in spec.perturb:
        t, r = spec.target, rng["target"]
        ang = r.uniform(0, 2 * math.pi)
        d = _u(r, t.distance_mm)
        v["target"] = {"displacement_mm": [d * math.cos(ang), d * math.sin(ang)], "distance_mm": d,
                       "time_fraction": _u(r, t.time_fraction_range)}
    if "height" in spec.perturb:
        h, r = spec.height, rng["height"]
        delta = float(r.choice(h.delta_mm)) if h.extremes_only else _u(r, h.delta_mm)
        v["height"] = {"delta_mm": delta}
    if "visual" in spec.dr:
        vi, r = spec.visual, rng["visual"]
        v["visual"] = {
            "light_direction_jitter_deg": _u(r, vi.light_direction_jitter_deg), "light_axis": _unit(r),
            "light_intensity_scale": _u(r, vi.light_intensity_scale),
            "light_color_scale": (1 + r.uniform(-vi.light_color_jitter, vi.light_color_jitter, 3)).tolist(),
            "object_color_offset": r.uniform(-vi.object_color_jitter, vi.object_color_jitter, 3).tolist(),
            "table_color_offset": r.uniform(-vi.table_color_jitter, vi.table_color_jitter, 3).tolist(),
            "background_color_offset": r.uniform(-vi.background_color_jitter, vi.background_color_jitter, 3).tolist(),
            "camera_position_jitter_mm": _u(r, vi.camera_position_jitter_mm), "camera_shift_axis": _unit(r),
            "camera_rotation_jitter_deg": _u(r, vi.camera_rotation_jitter_deg), "camera_rotation_axis": _unit(r),
        }
    if "physics" in spec.dr:
        ph, r = spec.physics, rng["physics"]
        v["physics"] = {"friction_scale": _u(r, ph.friction_scale), "mass_scale": _u(r, ph.mass_scale),
                        "damping_scale": _u(r, ph.damping_scale), "clearance_mm": _u(r, ph.clearance_mm)}
    if "tactile" in spec.dr:
        v["tactile"] = draw_tactile(spec.tactile, rng["tactile"])
    env_seed = int(env_ss.generate_state(1)[0])
    return EpisodeDraw(task=task, episode_index=episode_index, global_seed=global_seed, env_seed=env_seed, values=v)


def draw_tactile(ta, r: np.random.Generator) -> dict[str, Any]:
    """One tactile draw (the `tactile` group's values) from the TactileDR ranges `ta` and stream `r`."""
    return {
        "gel_stiffness_scale": _u(r, ta.gel_stiffness_scale),
        "led_intensity_scale": _u(r, ta.led_intensity_scale),
        "led_color_scale": (1 + r.uniform(-ta.led_color_jitter, ta.led_color_jitter, (3, 3))).tolist(),
        "background_offset": r.uniform(-ta.background_jitter, ta.background_jitter, 3).tolist(),
        "marker_pitch_mm": _u(r, ta.marker_pitch_mm), "grid_rotation_deg": _u(r, ta.grid_rotation_deg),
        "grid_offset_mm": [_u(r, ta.grid_translation_mm), _u(r, ta.grid_translation_mm)],
        "dot_jitter_mm": _u(r, ta.dot_jitter_mm), "dot_dropout": _u(r, ta.dot_dropout),
        "layout_seed": int(r.integers(2 ** 31)), "pixel_noise": _u(r, ta.pixel_noise),
        "noise_seed": int(r.integers(2 ** 31)),
    }
