"""The paper's perturbations happen in the scene when the draw asks for them, and the experts cope.

Physics only (no cameras, no touch): the experts here use the part contact force, not the gel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import tasks  # noqa: F401  (registers the ids)
from tasks.base import MAX_STEPS, asset_pose
from tasks.env import EnvConfig, TacsimEnv

PHYSICS = EnvConfig(cameras=False, tactile=False)


@pytest.fixture(scope="module")
def envs():
    made = {}

    def get(name):
        if name not in made:
            made[name] = TacsimEnv(name, PHYSICS)
        return made[name]

    yield get
    for env in made.values():
        env.close()


def _in_hand(task):
    """(along jaw mm, along fingers mm, tilt about the closing axis deg) of the held part."""
    body, built = (task.tool_body, task.tool_asset) if hasattr(task, "tool_body") else (task.part_body, task.part_asset)
    rel = task.robot.tcp_pose().inv() * asset_pose(task.world, body, built)
    tilt = rel.rotation * Rotation.from_euler("x", math.pi).inv()
    p = tilt.inv().apply(rel.p)
    return p[0] * 1000.0, p[2] * 1000.0, math.degrees(tilt.as_rotvec()[1])


def _run_expert(env, max_steps=None, record=None):
    obs, info = env.obs0
    expert = env.expert()
    for _ in range(max_steps or MAX_STEPS[env.env_id]):
        obs, _, terminated, _, info = env.step(expert.act(obs, info))
        if record is not None:
            record(env)
        if terminated:
            break
    return info, expert


def _reset(env, seed, values=None):
    env.obs0 = env.reset(seed=seed, options={"randomization": values} if values is not None else None)
    return env.task


GRASP = {"offset_mm": [4.0, -3.0], "rotation_deg": 8.0}


@pytest.mark.parametrize("name", ["PegInHole", "PlugInsertion"])
def test_grasp_offset_shows_in_the_hand(envs, name):
    env = envs(name)
    task = _reset(env, 5)
    assert task.applied_randomization == []
    nominal = _in_hand(task)
    target0 = task.target_frame().p.copy()
    task = _reset(env, 5, {"grasp": GRASP})
    assert task.applied_randomization == ["perturb.grasp"]
    np.testing.assert_allclose(task.target_frame().p, target0)       # the rest of the episode is the same
    jaw, fingers, tilt = _in_hand(task)
    lo, hi = {"PegInHole": (38.0, 42.0), "PlugInsertion": (22.0, 26.0)}[name]
    assert abs(jaw - 4.0) < 1.0 and abs(fingers - (0.5 * (lo + hi) - 3.0)) < 1.0 and abs(tilt - 8.0) < 1.5, \
        (jaw, fingers, tilt)
    assert abs(tilt - nominal[2]) > 4.0 or abs(jaw - nominal[0]) > 1.0


def test_grasp_is_clipped_where_the_geometry_needs_it(envs):
    env = envs("PegTransfer")
    task = _reset(env, 0, {"grasp": {"offset_mm": [5.0, 5.0], "rotation_deg": -10.0}, "target": {
        "displacement_mm": [30.0, 0.0], "time_fraction": 0.3}, "height": {"delta_mm": 20.0}})
    # Peg transfer applies the grasp (clipped to its limits), neither the jump nor the height.
    assert task.applied_randomization == ["perturb.grasp"]
    assert task.applied_perturbations["grasp"]["offset_mm"] == [3.0, 1.0]
    assert task.applied_perturbations["grasp"]["rotation_deg"] == -2.0


@pytest.mark.parametrize("name,delta", [("PegInHole", 20.0), ("PegInHole", -20.0), ("PlateWiping", -20.0),
                                        ("PlateWiping", 20.0)])
def test_surface_height_changes_by_the_delta(envs, name, delta):
    env = envs(name)
    task = _reset(env, 2)
    body, built = (task.plate_body, task.plate_asset) if name == "PlateWiping" else (task.target_body,
                                                                                     task.board_asset)
    z0 = asset_pose(task.world, body, built).p.copy()
    table = task.world.bodies["table"]
    table_z0 = task.world.pb.getBasePositionAndOrientation(table.uid)[0][2]
    task = _reset(env, 2, {"height": {"delta_mm": delta}})
    assert task.applied_randomization == ["perturb.height"]
    z1 = asset_pose(task.world, body, built).p
    np.testing.assert_allclose(z1 - z0, [0.0, 0.0, delta / 1000.0], atol=1e-6)
    table_z = task.world.pb.getBasePositionAndOrientation(table.uid)[0][2]
    assert table_z - table_z0 == pytest.approx(min(delta, 0.0) / 1000.0, abs=1e-6)
    task = _reset(env, 2)                               # the next episode is nominal again
    np.testing.assert_allclose(asset_pose(task.world, body, built).p, z0, atol=1e-6)
    assert task.world.pb.getBasePositionAndOrientation(table.uid)[0][2] == pytest.approx(table_z0, abs=1e-9)


def test_target_jumps_once_mid_episode_and_the_expert_replans(envs):
    env = envs("PegInHole")
    draw = {"target": {"displacement_mm": [24.0, -32.0], "distance_mm": 40.0, "time_fraction": 0.3}}
    task = _reset(env, 4, draw)
    assert task.applied_randomization == ["perturb.target"]
    step = round(0.3 * task.nominal_episode_steps)
    assert task.applied_perturbations["target"]["step"] == step
    poses = [asset_pose(task.world, task.target_body, task.board_asset).p.copy()]
    info, expert = _run_expert(env, record=lambda e: poses.append(
        asset_pose(e.task.world, e.task.target_body, e.task.board_asset).p.copy()))
    jumps = np.linalg.norm(np.diff(np.array(poses), axis=0), axis=1)
    moved = np.flatnonzero(jumps > 1e-6)
    assert moved.tolist() == [step - 1]                 # poses[k] is after step k
    np.testing.assert_allclose(poses[step] - poses[step - 1], [0.024, -0.032, 0.0], atol=1e-6)
    assert expert.replans == 1
    assert info["success"], info


@pytest.mark.parametrize("name,values", [
    ("PegInHole", {"grasp": GRASP}),
    ("PegInHole", {"height": {"delta_mm": 20.0}}),
    ("PegInHole", {"height": {"delta_mm": -20.0}}),
    ("PlugInsertion", {"grasp": GRASP}),
    ("PlugInsertion", {"target": {"displacement_mm": [-30.0, 30.0], "time_fraction": 0.4}}),
])
def test_expert_copes(envs, name, values):
    env = envs(name)
    _reset(env, 1, values)
    info, _ = _run_expert(env)
    assert info["success"], info
