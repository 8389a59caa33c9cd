"""Clearance randomization: the drawn clearance is the gap PyBullet really has (physics only)."""

import numpy as np
import pytest

import tasks  # noqa: F401  (registers the ids)
from tasks.clearance import LEVELS_MM, requested_clearance_mm
from tasks.env import EnvConfig, TacsimEnv

PHYSICS = EnvConfig(cameras=False, tactile=False)


def _bore_radius_mm(env, centre_xy_mm, below_mouth_m: float) -> np.ndarray:
    """Distances (mm) from a hole's axis to its wall, by 96 horizontal ray casts from the axis."""
    from tasks.base import asset_pose
    task = env.task
    built = getattr(task, "board_asset", None) or task.socket_asset
    # The hole centre in the world: the counterpart's asset frame carries the hole offsets.
    centre = asset_pose(env.world, task.target_body, built).apply(np.array([*centre_xy_mm, 0.0]) / 1000.0)
    origin = np.array([centre[0], centre[1], task.target_frame().p[2] - below_mouth_m])
    ang = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    ends = origin + 0.02 * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
    hits = env.world.pb.rayTestBatch([origin.tolist()] * len(ang), ends.tolist())
    assert all(h[0] == task.target_body.uid for h in hits), "every ray must hit the active counterpart"
    return np.array([h[2] * 20.0 for h in hits])


@pytest.mark.parametrize("env_id, inner_radius_mm, hole, below_mouth_m", [
    ("tacsim/PegInHole-v0", 6.0, "round_hole_center_mm", 0.010),
    ("tacsim/PlugInsertion-v0", 2.0, "hole_centers_mm", 0.019 + 0.010),  # mouth frame sits a pin length up
])
def test_drawn_clearance_is_the_gap_in_pybullet(env_id, inner_radius_mm, hole, below_mouth_m):
    env = TacsimEnv(env_id, PHYSICS, clearance_levels=True)
    try:
        nominal = env.task.clearance_mm
        for want, used in ((0.22, 0.2), (0.5, 0.5), (0.33, 0.35), (None, nominal)):
            options = {"randomization": {"physics": {"clearance_mm": want}}} if want is not None else None
            env.reset(seed=0, options=options)
            task = env.task
            assert task.clearance_mm == pytest.approx(used)
            assert ("physics.clearance" in task.applied_randomization) == (want is not None)
            built = getattr(task, "board_asset", None) or task.socket_asset
            centres = built.facts[hole]
            centres = [centres] if np.ndim(centres) == 1 else centres
            for c in centres:
                r = _bore_radius_mm(env, c, below_mouth_m)
                # The bore is a polygon (24 or 32 sides) whose apothem is pin/peg radius + clearance.
                assert r.min() == pytest.approx(inner_radius_mm + used, abs=0.01)
                assert r.max() < (inner_radius_mm + used) / np.cos(np.pi / 24) + 0.01
            # Only the active counterpart is anywhere near the table.
            mouth = task.target_frame().p
            near = [b for b in env.world.bodies.values()
                    if np.linalg.norm(np.asarray(env.world.pb.getBasePositionAndOrientation(b.uid)[0]) - mouth) < 1.0]
            variants = [b for b in near if b.name.startswith(task.target_body.name.split("_clearance")[0])]
            assert variants == [task.target_body]
    finally:
        env.close()


def test_clearance_levels_cover_the_spec_range_and_bad_values_are_refused():
    from randomization.specs import PhysicsDR
    lo, hi = PhysicsDR().clearance_mm
    assert min(LEVELS_MM) <= lo and max(LEVELS_MM) >= hi
    assert requested_clearance_mm(None) is None
    assert requested_clearance_mm({"randomization": {"physics": {"friction_scale": 1.0}}}) is None
    with pytest.raises(ValueError, match="clearance_mm must be a positive"):
        requested_clearance_mm({"randomization": {"physics": {"clearance_mm": -0.1}}})


def test_clearance_needs_the_levels_and_they_are_opt_in():
    env = TacsimEnv("tacsim/PegInHole-v0", PHYSICS)
    try:
        assert len(env.task.boards.variants) == 1  # no parked copies by default
        with pytest.raises(ValueError, match="clearance_levels=True"):
            env.reset(seed=0, options={"randomization": {"physics": {"clearance_mm": 0.3}}})
    finally:
        env.close()
