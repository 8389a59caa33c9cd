"""Clearance randomization: the fixed counterpart of an insertion, built at several clearances.

Clearance is geometry, and PyBullet cannot resize a loaded collision shape (and leaks memory when
URDFs are reloaded), so a task that supports it (``supports_clearance = True``), when built with
``clearance_levels=True`` (the factory does so under ``--dr physics``), loads one copy of its
counterpart per clearance level at scene load, in a fixed order, and parks the unused copies out of
sight under the table. A reset moves the copy nearest to the drawn clearance into place. Loading
every level up front keeps the set of bodies (and so PyBullet's uids and pair order) the same in
every process, which keeps episodes bit-identical across workers and resumes; the builds are
cached, so only the first run on a machine pays for them (~0.3 s a level). Parked copies still
cost PyBullet a little per step (their bounding boxes are updated), which is why it is opt-in.

The draw's ``physics.clearance_mm`` is snapped to the nearest level; the value really used is the
task's ``clearance_mm`` and the episode's ``applied`` list says ``physics.clearance``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tacsim.transforms import Pose

LEVELS_MM = (0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)  # covers the physics spec's default range
PARK_AT = np.array([0.5, 0.0, -2.0])  # m: 2 m under the table, out of every view; 0.1 m apart


def requested_clearance_mm(options: dict | None) -> float | None:
    """The clearance a reset's ``options["randomization"]`` asks for, or None."""
    values = (options or {}).get("randomization") or {}
    physics = values.get("physics") or {}
    c = physics.get("clearance_mm")
    if c is None:
        return None
    c = float(c)
    if not np.isfinite(c) or c <= 0:
        raise ValueError(f"physics.clearance_mm must be a positive number, got {physics['clearance_mm']!r}")
    return c


class ClearanceVariants:
    """One counterpart body per clearance level; exactly one is in the scene at a time.

    Args:
        world: the World.
        nominal: (body, built asset, clearance mm) of the counterpart the task already loaded.
        asset: its ``assets`` registry name; ``params`` its parameters (``clearance_mm`` is varied).
        friction: lateral friction the task gives the counterpart.
        enabled: load the levels; without them only the nominal counterpart exists and a requested
            clearance is an error.
    """

    def __init__(self, world, nominal: tuple, asset: str, params, friction: float, enabled: bool = True):
        import assets
        from tasks.base import load_asset
        self.world = world
        body, built_nominal, nominal_mm = nominal
        self.nominal_mm = float(nominal_mm)
        self.enabled = bool(enabled)
        self.variants: dict[float, tuple] = {self.nominal_mm: (body, built_nominal)}
        for i, c in enumerate(LEVELS_MM if self.enabled else ()):
            if abs(c - self.nominal_mm) < 1e-9:
                continue
            built = assets.build_asset(asset, dataclasses.replace(params, clearance_mm=c))
            b = load_asset(world, built, f"{asset}_clearance_{c:.2f}mm", fixed=True)
            world.pb.changeDynamics(b.uid, -1, lateralFriction=friction)
            self.variants[c] = (b, built)
            self._park(b, built, i)
        self.active_mm = self.nominal_mm

    def _park(self, body, built, index: int) -> None:
        from tasks.base import set_asset_pose
        set_asset_pose(self.world, body, built, Pose(PARK_AT - [0.0, 0.0, 0.1 * index]))
        if self.world.scene is not None:
            self.world.set_visibility(body, False)

    def select(self, clearance_mm: float | None) -> tuple:
        """Bring in the level nearest ``clearance_mm`` (None: the nominal one); park the previous one.
        Returns (body, built asset, clearance mm used). The caller then poses the returned body."""
        if clearance_mm is not None and not self.enabled:
            raise ValueError("this env was built without clearance levels: pass clearance_levels=True to the task "
                             "(TacsimEnv(task, clearance_levels=True)) to randomize physics.clearance_mm")
        want = self.nominal_mm if clearance_mm is None else min(self.variants, key=lambda c: abs(c - clearance_mm))
        if want != self.active_mm:
            old_body, old_asset = self.variants[self.active_mm]
            self._park(old_body, old_asset, sorted(self.variants).index(self.active_mm))
            body, _ = self.variants[want]
            if self.world.scene is not None:
                self.world.set_visibility(body, True)
            self.active_mm = want
        body, asset = self.variants[want]
        return body, asset, want
