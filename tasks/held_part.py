"""A held part in free space: how steady the part and its imprint on the gel stay while the expert
carries it (phases approach and pre-contact), under either gel compliance mode.

Before the held-part fix of 2026-12-20 the foundation feedback's imprint fluctuated (docs/sensor.md,
"Gel mechanics"). `held_part_trace` is that measurement: `bench/bench_compliance.py --only holding` prints
it, tests/tasks/test_held_part.py asserts it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tacsim.gelsight.config import SensorConfig, resolve_sensor_config
from tasks.base import MAX_STEPS
from tasks.env import EnvConfig, TacsimEnv


def sensor_with_compliance(compliance: str) -> SensorConfig:
    """The shipped sensor (calibrated optics) with the gel's compliance mode `compliance` ("foundation" or
    "penalty", tacsim.gelsight.config)."""
    cfg = resolve_sensor_config()
    return cfg.replace(gel=dataclasses.replace(cfg.gel, compliance=compliance))


def compliance_env(task: str, compliance: str, tactile_scale: float = 0.25) -> TacsimEnv:
    """A TacsimEnv of `task` with `sensor_with_compliance(compliance)`, touch on, cameras off; the sensor
    is handed to the env as a config object (its EnvConfig.sensor stays None, the shipped YAML it was
    derived from)."""
    return TacsimEnv(task, EnvConfig(cameras=False, tactile=True, tactile_scale=tactile_scale),
                     sensor_config=sensor_with_compliance(compliance))


def held_part_trace(task: str, seed: int, compliance: str) -> dict:
    """The task's expert holding its part before the part meets the world (phases approach and
    pre-contact), touch at quarter size.

    Returns:
        ``task`` (the id) and, per step, lists: ``model_n`` (the sensor's reported normal force),
        ``engine_n`` (PyBullet's), ``points`` (PyBullet's contact points on the gel),
        ``stiffness_n_per_m`` (the gel's), ``turn_deg`` and ``slip_mm`` (how far the part turned and
        slipped in the hand since the first step).
    """
    env = compliance_env(task, compliance)
    out = {k: [] for k in ("model_n", "engine_n", "points", "stiffness_n_per_m", "turn_deg", "slip_mm")}
    try:
        sensor = env.robot.sensor
        obs, info = env.reset(seed=seed)
        expert, first = env.expert(), None
        for _ in range(MAX_STEPS[env.env_id]):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            if info["phase"] not in ("approach", "pre-contact") or term or trunc:
                break
            rel = env.robot.tcp_pose().inv() * env.task.part_pose()
            first = rel if first is None else first
            d = first.inv() * rel
            out["model_n"].append(info["tactile_normal_force_n"])
            out["engine_n"].append(sensor.engine_normal_force_n)
            out["points"].append(len(sensor.contacts()))
            out["stiffness_n_per_m"].append(sensor.contact_stiffness_n_per_m)
            out["turn_deg"].append(float(np.degrees(np.linalg.norm(d.rotation.as_rotvec()))))
            out["slip_mm"].append(float(np.linalg.norm(d.p) * 1000.0))
        out["task"] = env.env_id
    finally:
        env.close()
    return out
