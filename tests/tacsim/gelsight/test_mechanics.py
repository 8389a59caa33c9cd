"""Gel mechanics: normal force from the indentation field (elastic foundation), shear and twist from
the load the gel carries, friction limit and slip. Unit checks on analytic maps, then real scenes
(PyBullet + SAPIEN depth) through the press rig and a block held on the gel by external loads."""

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from tacsim.gelsight import mechanics as mech
from tacsim.gelsight.config import SensorConfig
from tacsim.gelsight.sensor import GelSightSensor
from tacsim.press import PressConfig, run_press
from tacsim.transforms import Pose
from tacsim.world import World, WorldConfig
from tests.tacsim.gelsight.helpers import sphere_indentation

CFG = SensorConfig()
G = CFG.gel
# The two compliance modes, named so each test keeps its mode whatever the shipped default (the
# feedback, docs/sensor.md "Gel mechanics").
FOUNDATION = CFG.replace(gel=dataclasses.replace(G, compliance="foundation"))
PENALTY = CFG.replace(gel=dataclasses.replace(G, compliance="penalty"))
K_F = mech.foundation_stiffness_n_per_mm3(G.foundation_modulus_mpa, G.thickness_mm)  # N / mm^3
K_S = G.shear_stiffness_n_per_mm


def test_patch_integrals_of_a_spherical_cap():
    R, d = 5.0, 0.8
    p = mech.contact_patch(sphere_indentation(CFG, R, d, centre_mm=(1.0, -2.0)), CFG.mm_per_px)
    assert p.volume_mm3 == pytest.approx(mech.spherical_cap_volume_mm3(R, d), rel=0.01)
    a2 = 2 * R * d - d * d
    assert p.area_mm2 == pytest.approx(math.pi * a2, rel=0.02)
    cx = (CFG.width_px - 1) / 2 + 1.0 / CFG.mm_per_px
    cy = (CFG.height_px - 1) / 2 - 2.0 / CFG.mm_per_px
    assert p.centroid_px == pytest.approx((cx, cy), abs=0.05)
    assert p.gyration_mm2 == pytest.approx(a2 / 2, rel=0.03)  # a disc: J / A = a^2 / 2
    assert mech.contact_patch(np.zeros((CFG.height_px, CFG.width_px)), CFG.mm_per_px).empty


def test_load_shear_is_load_over_stiffness_then_stops_at_the_friction_limit():
    p = mech.contact_patch(sphere_indentation(CFG, 5.0, 1.0), CFG.mm_per_px)
    s, tw = mech.load_shear((1.0, -0.5), 2.0, normal_n=10.0, patch=p, friction=0.5, shear_stiffness_n_per_mm=2.0)
    assert s == pytest.approx([0.5, -0.25]) and tw == pytest.approx(2.0 / (2.0 * p.gyration_mm2))
    s, _ = mech.load_shear((30.0, 40.0), 0.0, normal_n=10.0, patch=p, friction=0.5, shear_stiffness_n_per_mm=2.0)
    assert s == pytest.approx([1.5, 2.0])  # |F| = 50 N > mu N = 5 N: the shear sits at mu N / k, along F
    _, tw = mech.load_shear((0.0, 0.0), 1e3, normal_n=10.0, patch=p, friction=0.5, shear_stiffness_n_per_mm=2.0)
    assert tw == pytest.approx(mech.twist_limit_rad(10.0, 0.5, p, 2.0))


@pytest.fixture(scope="module")
def sphere_presses():
    return {d: run_press(PressConfig(indenter="sphere", radius_mm=4.0, depth_mm=d, sensor=PENALTY)) for d in (0.5, 1.0, 2.0)}


def test_sphere_force_follows_the_cap_volume_not_a_linear_spring(sphere_presses):
    """The shipped contact-point force was linear in depth (9.8 / 19.9 / 39.8 N at 0.5 / 1 / 2 mm)."""
    force = {}
    for d, r in sphere_presses.items():
        depth = float(r.frame.indentation_mm.max())
        assert depth == pytest.approx(d, abs=0.02)
        force[d] = r.frame.normal_force_n
        assert force[d] == pytest.approx(K_F * mech.spherical_cap_volume_mm3(4.0, depth), rel=0.02)
    # pi d^2 (3R - d) / 3: doubling a shallow press nearly quadruples the force.
    assert force[1.0] / force[0.5] == pytest.approx(4 * 11 / 11.5, rel=0.03)
    assert force[2.0] / force[1.0] == pytest.approx(4 * 10 / 11, rel=0.03)
    # The reported force does not come from PyBullet's: with the constant per-point penalty the engine
    # pushes 20 kN/m x depth whatever the cap (test_engine_force_is_the_models_in_the_press_rig: the
    # feedback mode, where the engine follows the model).
    for d, r in sphere_presses.items():
        assert r.contact_points == 1
        assert r.engine_normal_force_n == pytest.approx(G.contact_stiffness_n_per_m * r.measured_depth_mm / 1000,
                                                        rel=0.03)


def _analytic_volume_mm3(indenter: str, r: float, d: float) -> float:
    """Indented volume of the press rig's primitives (their sizes as `tacsim.press` builds them)."""
    if indenter == "sphere":
        return mech.spherical_cap_volume_mm3(r, d)
    if indenter == "cube":                  # face 2r x 2r
        return (2 * r) ** 2 * d
    if indenter == "edge":                  # a right-angled edge 4r long: triangle of depth d, width 2d
        return 4 * r * d * d
    if indenter == "cylinder":              # lying, length 3r: circular segment times length
        seg = r * r * math.acos((r - d) / r) - (r - d) * math.sqrt(2 * r * d - d * d)
        return 3 * r * seg
    raise ValueError(indenter)


def test_force_is_the_indented_volume_whatever_the_contact_point_count():
    """Sphere, edge, cylinder and cube get 1, 2, 3-4 and 4 PyBullet contact points; the force is
    the foundation's over each one's analytic volume (before: 19.5 N per contact point)."""
    counts = set()
    for indenter in ("sphere", "edge", "cylinder", "cube"):
        r = run_press(PressConfig(indenter=indenter, radius_mm=4.0, depth_mm=1.0))
        # PyBullet's penetration: exact for primitives (no collision margin), and unlike the
        # rendered map's peak it does not lose an edge's ridge between pixels.
        depth = r.measured_depth_mm
        counts.add(r.contact_points)
        expected = K_F * _analytic_volume_mm3(indenter, 4.0, depth)
        assert r.frame.normal_force_n == pytest.approx(expected, rel=0.04), indenter
    assert len(counts) >= 3


def test_force_does_not_depend_on_the_tessellation(tmp_path):
    forces = []
    for i, mesh in enumerate((trimesh.creation.icosphere(subdivisions=4, radius=4.0),       # 5120 faces
                              trimesh.creation.uv_sphere(radius=4.0, count=[24, 24]))):    # ~1100 faces
        path = tmp_path / f"sphere{i}.stl"
        mesh.export(path)
        r = run_press(PressConfig(indenter=str(path), depth_mm=1.0))
        depth = float(r.frame.indentation_mm.max())
        assert r.frame.normal_force_n == pytest.approx(K_F * mech.spherical_cap_volume_mm3(4.0, depth), rel=0.03)
        forces.append((r.frame.normal_force_n, depth))
    (f0, d0), (f1, d1) = forces
    if abs(d0 - d1) < 0.01:
        assert f0 == pytest.approx(f1, rel=0.03)


@pytest.mark.parametrize("indenter", ["sphere", "cube"])
def test_a_pure_press_gives_no_shear_and_a_cube_presses_flat(indenter):
    r = run_press(PressConfig(indenter=indenter, radius_mm=4.0, depth_mm=1.0))
    f = r.frame
    assert np.hypot(*f.shear_mm) < 0.01 and abs(math.degrees(f.twist_rad)) < 0.05
    assert np.abs(f.marker_displacement).max() < 20  # the bulge only; no shear field on top
    if indenter == "cube":
        # Before: the cube rocked on the gel, 1.09 -> 0.93 mm across its face, and twisted 1.4
        # degrees, so its rasterised edges had steps; now flat, square to the image axes.
        ys, xs = np.nonzero(f.contact_mask)
        inner = f.indentation_mm[ys.min() + 4:ys.max() - 3, xs.min() + 4:xs.max() - 3]
        assert inner.max() - inner.min() < 0.02
        box = (ys.max() - ys.min() + 1) * (xs.max() - xs.min() + 1)
        assert f.contact_mask.sum() / box > 0.99


def _held_block(lateral_n, steps=50, press_n=10.0, stop_after_mm=None):
    """A 8 mm block held on the gel by a normal load, with a lateral load ramped in over 20 control
    steps: the gel carries the lateral load through friction, as a gripped part pushing on the
    world does. Returns (frames, block x displacements mm, PyBullet normal loads N)."""
    frames, moved, loads = [], [], []
    with World(WorldConfig(physics_hz=480.0, control_hz=20.0)) as w:
        t = G.thickness_mm / 1000
        gel = w.add_primitive("gel", "box", (0.03, 0.03, t / 2), pose=Pose([0, 0, -t / 2]))  # wider than the view
        sensor = GelSightSensor(w, gel, -1, Pose([0, 0, -t / 2]), CFG)
        block = w.add_primitive("block", "box", (0.004, 0.004, 0.004), mass=0.05, pose=Pose([0, 0, 0.004]))
        for i in range(steps):
            a = min(1.0, i / 20)
            for _ in range(w.config.substeps):
                w.pb.applyExternalForce(block.uid, -1, [a * lateral_n[0], a * lateral_n[1], -press_n], [0, 0, 0],
                                        w.pb.WORLD_FRAME)
                w.pb.stepSimulation()
            w.sync_render()
            frames.append(sensor.read())
            moved.append(w.pb.getBasePositionAndOrientation(block.uid)[0][0] * 1000)
            # The frame's own load: a read that changed the gel's stiffness rebuilt its contact points,
            # whose forces PyBullet reports as zero until the next step.
            loads.append(sensor.engine_normal_force_n)
            if stop_after_mm is not None and abs(moved[-1]) > stop_after_mm:
                break
    return frames, moved, loads


def _contact_marker_shift_mm(f, still):
    """Mean displacement (mm) of the markers on the contact, relative to the same press unloaded."""
    m = f.markers_initial.round().astype(int)
    on = f.contact_mask[m[:, 1].clip(0, CFG.height_px - 1), m[:, 0].clip(0, CFG.width_px - 1)]
    assert on.sum() >= 9
    return (f.markers_current - still.markers_current)[on].mean(axis=0) * CFG.mm_per_px


@pytest.fixture(scope="module")
def still_block():
    return _held_block((0.0, 0.0))[0][-1]


@pytest.mark.parametrize("lateral_n", [(2.0, 0.0), (4.0, 0.0), (0.0, -3.0)])
def test_held_block_shears_the_markers_by_load_over_stiffness(still_block, lateral_n):
    """Below the friction limit (0.5 x 10.5 N here) the block does not move on the gel, yet the
    markers on the contact shift by load / shear stiffness (before: the shear followed the block's
    displacement, ~0, as the held peg's 0.07-0.10 mm under 3.5-5 N showed)."""
    frames, moved, _ = _held_block(lateral_n)
    f = frames[-1]
    assert abs(moved[-1]) < 0.1
    expected = np.asarray(lateral_n) / K_S
    assert np.asarray(f.shear_mm) == pytest.approx(expected, rel=0.2, abs=0.05)
    assert _contact_marker_shift_mm(f, still_block) == pytest.approx(expected, rel=0.2, abs=0.05)
    assert np.asarray(f.shear_force_n) == pytest.approx(np.asarray(lateral_n), rel=0.2, abs=0.1)


def test_held_block_slips_beyond_the_friction_limit():
    frames, moved, loads = _held_block((8.0, 0.0), steps=40, stop_after_mm=2.0)
    assert abs(moved[-1]) > 1.0  # 8 N > mu N = 0.5 x 10.5 N: it slides
    mu = G.friction * 0.5        # gel friction x the block's (PyBullet multiplies them)
    limits = [mu * n / K_S for n in loads]
    shear = [float(np.hypot(*f.shear_mm)) for f in frames]
    assert all(s <= lim * 1.01 for s, lim in zip(shear, limits))
    assert shear[-1] == pytest.approx(limits[-1], rel=0.05)


def test_held_peg_shears_the_markers_by_the_load_the_gel_carries():
    """The issue's case: the PegInHole expert holding its peg (seed 3, the first 15 steps, before the
    peg meets the board). PyBullet holds the peg rigidly (it moves < 0.02 mm on the gel), the gel
    carries about 5 N of friction load, and the markers on the contact move by load / k (before:
    0.011-0.014 mm of shear and 2.4 px of marker motion at this load)."""
    from tacsim.gelsight import optics_numpy as on
    from tacsim.gelsight.sensor import transmitted_load
    from tasks.env import EnvConfig, TacsimEnv
    env = TacsimEnv("PegInHole", EnvConfig(cameras=False, tactile=True))
    try:
        obs, info = env.reset(seed=3)
        expert, sensor = env.expert(), env.robot.sensor
        k = sensor.config.gel.shear_stiffness_n_per_mm
        checked = 0
        for _ in range(15):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            if info["phase"] != "pre-contact" or not sensor.contacts():
                continue
            f = sensor.read()
            to_gel = sensor.gel_pose().inv()
            cx, cy = mech.contact_patch(f.indentation_mm, CFG.mm_per_px).centroid_px
            centre = np.array([(cx - (CFG.width_px - 1) / 2) * CFG.mm_per_px,
                               (cy - (CFG.height_px - 1) / 2) * CFG.mm_per_px, G.thickness_mm]) / 1000
            load, _ = transmitted_load(sensor.contacts(), to_gel, centre)
            if np.hypot(*load) < 2.0:
                continue
            expected = load / k
            assert np.asarray(f.shear_mm) == pytest.approx(expected, rel=0.2, abs=0.05)
            # The marker field's shear part: this frame minus the same indentation rendered unsheared.
            still = on.render_frame(f.indentation_mm, sensor.const)
            m = f.markers_initial.round().astype(int)
            onc = f.contact_mask[m[:, 1].clip(0, CFG.height_px - 1), m[:, 0].clip(0, CFG.width_px - 1)]
            assert onc.sum() >= 4
            shift = (f.markers_current - still.markers_current)[onc].mean(axis=0) * CFG.mm_per_px
            assert shift == pytest.approx(expected, rel=0.2, abs=0.05)
            checked += 1
        assert checked >= 5
    finally:
        env.close()


# -- PyBullet's compliance follows the foundation (mechanics.compliance_update, GelSightSensor.read) --

def test_compliance_update_moves_toward_the_model_within_its_bounds():
    lo_hi = (1000.0, 100000.0)
    assert mech.compliance_update(20000.0, 10.0, 10.3, lo_hi) == 20000.0      # inside the 5 % dead band
    assert mech.compliance_update(20000.0, 0.0, 10.0, lo_hi) == 20000.0       # no indentation rendered
    assert mech.compliance_update(20000.0, 10.0, 0.0, lo_hi) == 20000.0       # no engine load
    softer = mech.compliance_update(20000.0, 5.0, 20.0, lo_hi)                # engine too strong
    assert softer == pytest.approx(20000.0 * 0.25 ** mech.COMPLIANCE_GAIN, rel=0.01)
    assert mech.compliance_update(20000.0, 1000.0, 1.0, lo_hi) == pytest.approx(40000.0, rel=0.01)  # x2 at most
    assert mech.compliance_update(1500.0, 1.0, 100.0, lo_hi) == 1000.0        # the floor
    assert mech.compliance_update(90000.0, 100.0, 1.0, lo_hi) == 100000.0     # the ceiling


def test_a_contacts_first_update_takes_the_whole_step():
    """k <- k * model / engine at a contact's first update (exact under a held depth), still within
    the dead band, the x2 cap and the grid; 1/3 of it in log after."""
    lo_hi = (1000.0, 100000.0)
    assert mech.compliance_update(20000.0, 17.09, 20.02, lo_hi, first=True) == pytest.approx(17073.0, rel=0.01)
    assert mech.compliance_update(20000.0, 17.09, 20.02, lo_hi) == pytest.approx(18964.0, rel=0.01)
    assert mech.compliance_update(20000.0, 10.0, 10.3, lo_hi, first=True) == 20000.0
    assert mech.compliance_update(20000.0, 1.0, 20.0, lo_hi, first=True) == pytest.approx(10000.0, rel=0.01)


@pytest.mark.parametrize("indenter,depth", [("sphere", 1.0), ("cylinder", 1.0), ("cylinder", 2.0), ("cube", 1.0)])
def test_engine_force_is_the_models_in_the_press_rig(indenter, depth):
    """PyBullet's summed normal force on the gel equals the foundation's at the same frame within
    20 % (stated: 5 %, the dead band). Before, with 20 kN/m per contact point, a sphere at 1 mm
    pushed 19.8 N against the model's 7.2 N and a lying cylinder 58.5 N against 26.9 N; re-setting
    the stiffness from the geometry alone gave the cylinder 87.5 N (its older contact points kept
    their stiffness), and a 2 mm cylinder cycled between one and two contact points."""
    r = run_press(PressConfig(indenter=indenter, radius_mm=4.0, depth_mm=depth, sensor=FOUNDATION))
    assert r.measured_depth_mm == pytest.approx(depth, abs=0.02)
    assert r.engine_normal_force_n == pytest.approx(r.frame.normal_force_n, rel=0.2)
    assert r.engine_normal_force_n == pytest.approx(r.frame.normal_force_n, rel=0.06)


def _sphere_under_load(force_n, reads=40):
    """A 4 mm sphere pushed onto the gel by a constant force, the sensor read once per control step
    (as the env does). Returns per read: PyBullet penetration (mm), engine force, model force, k."""
    rows = []
    with World(WorldConfig(physics_hz=480.0, control_hz=20.0)) as w:
        t = G.thickness_mm / 1000
        gel = w.add_primitive("gel", "box", (0.03, 0.03, t / 2), pose=Pose([0, 0, -t / 2]))
        sensor = GelSightSensor(w, gel, -1, Pose([0, 0, -t / 2]), FOUNDATION)
        ball = w.add_primitive("ball", "sphere", 0.004, mass=0.05, pose=Pose([0, 0, 0.004]))
        w.pb.changeDynamics(ball.uid, -1, linearDamping=0.0)
        for _ in range(reads):
            for _ in range(w.config.substeps):
                w.pb.applyExternalForce(ball.uid, -1, [0, 0, -force_n], [0, 0, 0], w.pb.WORLD_FRAME)
                w.pb.stepSimulation()
            w.sync_render()
            cps = sensor.contacts()  # the frame the read sees
            pen, engine = max((-c[8] for c in cps), default=0.0) * 1000, sum(c[9] for c in cps)
            f = sensor.read()
            stiffness = w.pb.getDynamicsInfo(gel.uid, -1)[9]  # what PyBullet uses from now on
            rows.append((pen, engine, f.normal_force_n, stiffness))
    return rows


@pytest.fixture(scope="module")
def loaded_spheres():
    return {f: _sphere_under_load(f) for f in (2.0, 7.2)}


def test_a_loaded_sphere_sinks_by_the_cap_law(loaded_spheres):
    """Under a load F the engine's sphere sinks to the depth where 0.625 N/mm^3 x its cap volume is
    F: 1.01 mm at 7.2 N + its weight, 0.57 mm at 2 N + its weight (before: F / 20 kN/m, 0.38 and
    0.12 mm)."""
    for force, rows in loaded_spheres.items():
        load = force + 0.05 * 9.81  # the push and the 50 g sphere's weight
        pen = rows[-1][0]  # PyBullet's penetration of the primitive sphere
        lo, hi = 0.0, 3.0
        for _ in range(60):  # the cap law's depth for this load, by bisection
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if K_F * mech.spherical_cap_volume_mm3(4.0, mid) < load else (lo, mid)
        assert pen == pytest.approx(lo, rel=0.05), force


def test_the_stiffness_settles_without_chatter(loaded_spheres):
    """The feedback converges in a few reads and then holds k exactly: over the last half of the
    run no update and the engine's force steady within 1 %."""
    for force, rows in loaded_spheres.items():
        k = [r[3] for r in rows]
        late = rows[len(rows) // 2:]
        assert len({r[3] for r in late}) == 1, (force, k)
        eng = [r[1] for r in late]
        assert max(eng) - min(eng) < 0.01 * force
        assert rows[-1][1] == pytest.approx(rows[-1][2], rel=0.06)
        # k moves one way only (no overshoot), from the configured 20 kN/m down
        steps = np.diff(np.log(k))
        assert np.all(steps <= 1e-12) or np.all(steps >= -1e-12), k


def test_resetting_the_compliance_does_the_same_whatever_k_was():
    """reset_compliance (every env reset, every config swap) puts k back and, in the feedback mode,
    drops the gel's manifolds with every body whatever k was (it gives each pair its filter entry,
    `_normalize_filter_pairs`). Before, it rebuilt them only if the feedback had moved k, so what
    Bullet kept from a reset depended on the episode before. Two rigs with a ball on the gel: one
    read (k moved), one not (k at the config's)."""
    listed = []
    for reads in (True, False):
        with World(WorldConfig(physics_hz=480.0, control_hz=20.0)) as w:
            t = G.thickness_mm / 1000
            gel = w.add_primitive("gel", "box", (0.03, 0.03, t / 2), pose=Pose([0, 0, -t / 2]))
            sensor = GelSightSensor(w, gel, -1, Pose([0, 0, -t / 2]), FOUNDATION)
            ball = w.add_primitive("ball", "sphere", 0.004, mass=0.05, pose=Pose([0, 0, 0.004]))
            for _ in range(8):
                for _ in range(w.config.substeps):
                    w.pb.applyExternalForce(ball.uid, -1, [0, 0, -5.0], [0, 0, 0], w.pb.WORLD_FRAME)
                    w.pb.stepSimulation()
                if reads:
                    w.sync_render()
                    sensor.read()
            moved = sensor.contact_stiffness_n_per_m != G.contact_stiffness_n_per_m
            assert moved == reads and len(sensor.contacts()) >= 1
            sensor.reset_compliance()
            assert w.pb.getDynamicsInfo(gel.uid, -1)[9] == G.contact_stiffness_n_per_m  # PyBullet has it
            listed.append(len(sensor.contacts()))
            w.pb.stepSimulation()
            assert len(sensor.contacts()) >= 1  # the contact is back at the next step
    assert listed == [0, 0]


def test_an_episode_does_not_depend_on_the_one_before(tmp_path):
    """With the feedback, PegInHole seed 1002 run after 1000 and 1001 in one env is the episode it is
    in a fresh env, step for step. A manifold rebuild leaves PyBullet a collision-filter entry for the
    pair, which changes the pair's numerics, so the episode depended on which pairs the earlier
    episodes had rebuilt (before: 34 steps after them against 43 fresh; with rebuilds made rare and no
    reset normalizing the entries, 7 of seeds 1000-1009 differed)."""
    from tasks.base import MAX_STEPS
    from tacsim.gelsight.config import load_sensor_config
    from tasks.env import EnvConfig, TacsimEnv
    shipped = load_sensor_config()
    path = tmp_path / "sensor.yaml"
    shipped.replace(gel=dataclasses.replace(shipped.gel, compliance="foundation")).save_yaml(path)

    def episode(env, seed):
        obs, info = env.reset(seed=seed)
        expert, digests = env.expert(), []
        for _ in range(MAX_STEPS[env.env_id]):
            obs, _, term, trunc, info = env.step(expert.act(obs, info))
            digests.append(env.world.state_digest())
            if term or trunc:
                break
        return digests

    runs = []
    for before in ((1000, 1001), ()):
        env = TacsimEnv("PegInHole", EnvConfig(cameras=False, tactile=True, tactile_scale=0.25, sensor=str(path)))
        try:
            for seed in before:
                episode(env, seed)
            runs.append(episode(env, 1002))
        finally:
            env.close()
    after, fresh = runs
    assert len(after) == len(fresh) and after == fresh


def test_penalty_mode_keeps_the_configured_stiffness():
    assert G.compliance == "foundation", "the shipped default (docs/sensor.md, \"Gel mechanics\")"
    r = run_press(PressConfig(indenter="sphere", radius_mm=4.0, depth_mm=1.0, sensor=PENALTY))
    assert r.engine_stiffness_n_per_m == G.contact_stiffness_n_per_m
    assert r.engine_normal_force_n == pytest.approx(G.contact_stiffness_n_per_m * r.measured_depth_mm / 1000, rel=0.03)
