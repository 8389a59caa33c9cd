"""Visual and physical randomization really change the scene (and are undone when off)."""

import numpy as np
import pytest

from randomization.sampling import draw_episode
from randomization.scene_dr import SceneRandomizer
from randomization.specs import RandomizationSpec


@pytest.fixture(scope="module")
def env():
    import tasks  # noqa: F401
    from tasks.env import EnvConfig, TacsimEnv
    e = TacsimEnv("tacsim/PegInHole-v0", EnvConfig(camera_height=32, camera_width=32, tactile_scale=0.25))
    yield e
    e.close()


def test_visual_randomization_changes_images_and_is_undone(env):
    r = SceneRandomizer(env)
    env.reset(seed=0)
    base = env._images()
    v = draw_episode(RandomizationSpec(dr=("visual",)), 0, env.env_id, 1).values
    assert set(r.apply(v)) >= {"visual.light", "visual.colors", "visual.cameras"}
    changed = env._images()
    for k in base:
        assert np.abs(changed[k].astype(int) - base[k].astype(int)).mean() > 1.0, k
    assert r.apply({}) == []
    restored = env._images()
    for k in base:
        assert np.array_equal(restored[k], base[k]), k


def test_physics_randomization_scales_friction_and_mass(env):
    r = SceneRandomizer(env)
    pb = env.world.pb
    nominal = dict(r.dynamics)
    v = draw_episode(RandomizationSpec(dr=("physics",)), 0, env.env_id, 2).values
    assert "physics.friction" in r.apply(v)
    ph = v["physics"]
    for (uid, link), nom in nominal.items():
        info = pb.getDynamicsInfo(uid, link)
        assert info[1] == pytest.approx(nom["lateralFriction"] * ph["friction_scale"], rel=1e-6)
        if nom["mass"] > 0:
            assert info[0] == pytest.approx(nom["mass"] * ph["mass_scale"], rel=1e-6)
    r.apply({})
    for (uid, link), nom in nominal.items():
        assert pb.getDynamicsInfo(uid, link)[1] == pytest.approx(nom["lateralFriction"], rel=1e-6)
