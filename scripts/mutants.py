"""A small mutation check: named bugs injected into the safety-critical paths, each with the tests
that must catch it.

    .venv/bin/python scripts/mutants.py            # baseline, then every mutant (`make mutants`)
    .venv/bin/python scripts/mutants.py --list
    .venv/bin/python scripts/mutants.py NAME ...   # some of them
    .venv/bin/python scripts/mutants.py --no-baseline NAME

A mutant is injected at import time, never by editing a file: `scripts/mutants_site/sitecustomize.py`
runs in every Python process started with that folder on PYTHONPATH and TACSIM_MUTANT=NAME (pytest
itself, the CLI subprocesses a test starts, the factory's spawned workers) and installs an import
hook. When the mutant's module is first imported the hook either patches it right after it ran (a
monkeypatch; done before any `from module import name` elsewhere binds the name, so those see the
bug too) or runs its source with one exact snippet replaced (to delete a branch; a snippet that is
no longer in the file is an error, not a silent no-op). Every process that applies the mutant logs
it, so a mutant whose module was never imported is reported as not applied rather than as survived.

Each mutant's tests run once without it first (the baseline; they must pass), then with it: the
mutant is CAUGHT when one of its tests fails, SURVIVED when they all pass. One line per mutant, a
summary, and exit status 1 if any mutant survived or could not be judged.
"""

from __future__ import annotations

import argparse
import importlib.abc
import importlib.util
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
SITE = Path(__file__).resolve().parent / "mutants_site"

FACTORY_RESUME = "tests/randomization/test_factory.py::test_kill_9_then_resume_remakes_only_the_unfinished_shard"
ROUNDTRIP = "tests/randomization/dataset/test_roundtrip.py"
EXPERT = "tests/tasks/test_tasks.py::test_expert_succeeds_in_the_factory_env_with_touch_on"
CONTRACT = "tests/randomization/dataset/test_lerobot_contract.py"
UPGRADE = "tests/randomization/dataset/test_upgrade.py"


@dataclass(frozen=True)
class Mutant:
    name: str
    bug: str
    module: str
    tests: tuple[str, ...]
    patch: Callable | None = None                      # patch(module), after the module ran
    replace: tuple[tuple[str, str], ...] = ()          # exact (old, new) snippets of the module's source
    note: str = ""
    keywords: str = ""                                 # pytest -k, to pick parametrized cases
    extra: dict = field(default_factory=dict)


# -- the patches (each receives the freshly imported module) -----------------------------------------

def _shard_never_complete(m):
    m.shard_is_complete = lambda root, shard, check_hash=True: False


def _finetune_skips_init(m):
    import sys as _sys
    orig = m.load_weights

    def load_weights(model, state, path):
        if _sys._getframe(1).f_code.co_name == "train_cmp":  # only the --init load; resume and loaders keep it
            return None
        return orig(model, state, path)
    m.load_weights = load_weights


def _optics_flat(m):
    import numpy as np
    orig = m.coarse_fields
    m.shade_height = lambda height, const: np.zeros(height.shape + (3,), np.float32)

    def coarse_fields(ind, const):
        ind_c, spread_c, stick_c = orig(ind, const)
        return ind_c, np.zeros_like(spread_c), stick_c
    m.coarse_fields = coarse_fields


def _shear_doubled(m):
    orig = m.GelSightSensor._shear_and_twist

    def _shear_and_twist(self, *a, **k):
        (sx, sy), twist = orig(self, *a, **k)
        return (2.0 * sx, 2.0 * sy), twist
    m.GelSightSensor._shear_and_twist = _shear_and_twist


def _gel_slippery(m):
    """The sensor sets the gel's friction to a tenth of its config (the grasp is on the gel)."""
    cls = m.GelSightSensor
    init, set_config = cls.__init__, cls.set_config

    def _soften(self):
        self.world.pb.changeDynamics(self.body.uid, self.link, lateralFriction=0.1 * self.config.gel.friction)

    def __init__(self, *a, **k):
        init(self, *a, **k)
        _soften(self)

    def _set_config(self, *a, **k):
        set_config(self, *a, **k)
        _soften(self)
    cls.__init__, cls.set_config = __init__, _set_config


def _skip_last_file(m):
    orig = m.verify_files
    m.verify_files = lambda root, entries, check_hash=True: orig(root, entries[:-1], check_hash=check_hash)


def _skip_sha256(m):
    orig = m.verify_files
    m.verify_files = lambda root, entries, check_hash=True: orig(root, entries, check_hash=False)


def _seed_ignores_episode(m):
    orig = m.episode_seed_sequence
    m.episode_seed_sequence = lambda global_seed, task, episode_index: orig(global_seed, task, 0)


def _no_reindex(m):
    m._reindex_shard = lambda root, manifest, *rest: manifest  # the shard keeps its provisional numbers


def _norm_ignores_background(m):
    orig = m.normalize_tactile
    m.normalize_tactile = lambda frames, background, cfg: orig(frames, None, cfg)


def _rotation_trick_on(m):
    vq = m.VectorQuantize
    m.VectorQuantize = lambda **kw: vq(**{**kw, "rotation_trick": True})


def _substeps_halved(m):
    m.WorldConfig.substeps = property(lambda self: int(round(self.physics_hz / self.control_hz)) // 2)


def _resume_loses_sampler(m):
    orig = m.Workspace.restore

    def restore(self, ck, path):
        state = self.sampler.bit_generator.state
        orig(self, ck, path)
        self.sampler.bit_generator.state = state
    m.Workspace.restore = restore


def _no_contact_flush(m):
    m.TacsimEnv._flush_contacts = lambda self: None


def _restore_every_episode(m):
    """The factory's randomizer as it was before b9aee80: a 'nominal' restore on every episode without
    physics DR (changeDynamics(mass=..., damping 0.04): PyBullet recomputes the inertia)."""
    def _physics(self, v):
        if v:
            return orig(self, v)
        pb = self.env.world.pb
        for (uid, link), nominal in self.dynamics.items():
            pb.changeDynamics(uid, link, lateralFriction=nominal["lateralFriction"])
            if nominal["mass"] > 0:
                pb.changeDynamics(uid, link, mass=nominal["mass"], linearDamping=0.04, angularDamping=0.04)
        return []
    orig = m.SceneRandomizer._physics
    m.SceneRandomizer._physics = _physics


def _markers_ignore_shear(m):
    import numpy as np
    orig = m.marker_displacement

    def marker_displacement(initial_px, spread, stick, shear_mm, twist_rad, centre_px, const):
        return orig(initial_px, spread, stick, np.zeros(2, np.float32), twist_rad, centre_px, const)
    m.marker_displacement = marker_displacement


MUTANTS: tuple[Mutant, ...] = (
    # The six of issue 19.
    Mutant("resume-rebuilds-every-shard", "shard_is_complete always False: resume redoes finished shards",
           "randomization.dataset.writer", (FACTORY_RESUME,), _shard_never_complete, note="issue 19 item 1"),
    Mutant("finetune-skips-pretrained-weights", "train_cmp(init=...) does not load the checkpoint's weights",
           "policy.pretrain.trainer",
           ("tests/policy/pretrain/test_trainer.py::test_fine_tune_starts_from_the_pretrained_weights",),
           _finetune_skips_init, note="issue 19 item 2"),
    Mutant("optics-flat-image", "shading and elastic deformation zero: a contact renders as the no-contact image",
           "tacsim.gelsight.optics_numpy",
           ("tests/tacsim/gelsight/test_optics_numpy.py::test_the_image_shows_the_sphere_contact_at_its_size",),
           _optics_flat, note="issue 19 item 3 (test rewritten by the sensor engineer, 03741f7)"),
    Mutant("sensor-shear-doubled", "the sensor reports twice the object's tangential displacement",
           "tacsim.gelsight.sensor", ("tests/tacsim/gelsight/test_sensor.py::test_shear_along_x_moves_contact_markers_along_x",),
           _shear_doubled, note="issue 19 item 4 (test rewritten by the sensor engineer, 03741f7)"),
    Mutant("gel-slippery", "the sensor sets the gel's friction to 0.1x its config (only with touch on)",
           "tacsim.gelsight.sensor", (EXPERT,), _gel_slippery, note="issue 19 item 5"),
    Mutant("validate-skips-last-manifest-file", "verify_files ignores each shard's last file (its episodes parquet)",
           "randomization.dataset.manifest", (ROUNDTRIP,), _skip_last_file, note="issue 19 item 6"),
    # More, across factory, physics, optics and policy.
    Mutant("validate-skips-sha256", "verify_files compares sizes only", "randomization.dataset.manifest",
           (ROUNDTRIP,), _skip_sha256),
    Mutant("validate-skips-timestamps", "validate never compares timestamps with frame_index / fps",
           "randomization.dataset.validate", (ROUNDTRIP,),
           replace=(('if not np.array_equal(ts[sel], (np.arange(e["length"]) / fps).astype(np.float32)):',
                     "if False:"),)),
    Mutant("validate-skips-video-frame-count", "validate never compares a video's frame count with the shard's rows",
           "randomization.dataset.validate", (ROUNDTRIP,), replace=(("if nf != n:", "if False:"),)),
    Mutant("seed-ignores-episode", "every episode draws from SeedSequence(seed, task, 0)",
           "randomization.sampling", ("tests/randomization/test_specs.py::test_draws_are_seeded_by_seed_task_and_episode_only",),
           _seed_ignores_episode),
    Mutant("finalize-keeps-shard-local-index", "finalize never renumbers a shard's frame index to the global one",
           "randomization.dataset.writer", ("tests/randomization/dataset/test_roundtrip.py::test_round_trip_is_exact_for_numbers_and_touch",),
           _no_reindex),
    Mutant("tasks-parquet-without-index", "tasks.parquet loses its pandas metadata (LeRobot then reads every task as 0, 1, ...)",
           "randomization.dataset.writer", (CONTRACT,),
           replace=(('return t.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})', "return t"),),
           note="issue 18"),
    Mutant("video-stats-per-frame", "a video's mean and std divided by its frames, not its pixels",
           "randomization.dataset.writer", (CONTRACT,),
           replace=(('denom = sum(p["pixels"] for p in parts) if feature["dtype"] == "video" else n', "denom = n"),),
           note="issue 18"),
    Mutant("upgrade-keeps-2d-markers", "upgrade leaves a format-1 (N, 2) declaration over the flat rows",
           "randomization.dataset.layout", (UPGRADE,),
           replace=(('elif len(feat["shape"]) > 1:', "elif False:"),), note="issue 18"),
    Mutant("world-substeps-halved", "12 physics substeps per 20 Hz control step instead of 24 (240 Hz)",
           "tacsim.world", ("tests/tacsim/test_world.py::test_config_rejects_non_integer_substeps", EXPERT),
           _substeps_halved),
    Mutant("reset-keeps-contact-caches", "reset does not flush PyBullet's contact caches (an episode depends on the one before)",
           "tasks.env", ("tests/tasks/test_tasks.py::test_same_seed_same_trajectory",), _no_contact_flush),
    Mutant("randomizer-restores-every-episode", "no physics drawn, the randomizer still resets mass and damping "
           "(PyBullet recomputes inertia)", "randomization.scene_dr",
           ("tests/randomization/test_scene_dr.py::test_physics_off_leaves_the_scene_as_loaded",
            "tests/tasks/test_tasks.py::test_expert_succeeds_in_the_factory_env_with_touch_on[tacsim/LightbulbScrewing-v0]"),
           _restore_every_episode, note="the bug the touch-on expert test found, fixed in b9aee80"),
    Mutant("markers-ignore-shear", "the optical model's markers do not follow the shear",
           "tacsim.gelsight.optics_numpy",
           ("tests/tacsim/gelsight/test_optics_numpy.py::test_shear_moves_contact_markers_along_shear_and_far_ones_less",),
           _markers_ignore_shear),
    Mutant("tactile-norm-ignores-background", "normalize_tactile scales raw pixels, ignoring the background",
           "policy.pretrain.data", ("tests/policy/pretrain/test_data.py::test_background_subtraction_and_division",),
           _norm_ignores_background),
    Mutant("vq-rotation-trick-on", "the contact-primitive quantizer uses the library default (rotation trick on)",
           "policy.pretrain.primitives",
           ("tests/policy/pretrain/test_modules.py::test_quantizer_shapes_and_straight_through_gradient",),
           _rotation_trick_on),
    Mutant("resume-loses-sampler-state", "a resumed training restarts the batch sampler's RNG",
           "policy.pretrain.trainer",
           ("tests/policy/pretrain/test_trainer.py::test_same_seed_same_weights_and_resume_equals_uninterrupted",),
           _resume_loses_sampler),
)
BY_NAME = {m.name: m for m in MUTANTS}


# -- injection (runs inside the mutated processes) ---------------------------------------------------

class _Injector(importlib.abc.MetaPathFinder):
    def __init__(self, mutant: Mutant):
        self.mutant = mutant

    def find_spec(self, name, path, target=None):
        if name != self.mutant.module:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        else:
            return None
        sys.meta_path.remove(self)  # once
        loader, mutant = spec.loader, self.mutant
        run = loader.exec_module

        def exec_module(module):
            if mutant.replace:
                src = loader.get_source(name)
                for old, new in mutant.replace:
                    if src.count(old) != 1:
                        raise RuntimeError(f"mutant {mutant.name}: {old!r} occurs {src.count(old)} times in {name}, "
                                           "not once: update the mutant to the source")
                    src = src.replace(old, new)
                exec(compile(src, spec.origin, "exec"), module.__dict__)
            else:
                run(module)
            if mutant.patch is not None:
                mutant.patch(module)
            log = os.environ.get("TACSIM_MUTANT_LOG")
            if log:
                with open(log, "a") as f:
                    f.write(f"{mutant.name} {os.getpid()}\n")
        loader.exec_module = exec_module
        return spec


def install(name: str) -> None:
    """Called by mutants_site/sitecustomize.py at interpreter start-up."""
    if name not in BY_NAME:
        raise SystemExit(f"TACSIM_MUTANT={name!r}: no such mutant ({', '.join(BY_NAME)})")
    sys.meta_path.insert(0, _Injector(BY_NAME[name]))


# -- the runner --------------------------------------------------------------------------------------

def _pytest(tests: list[str], mutant: str | None, log: str | None) -> tuple[int, str, float]:
    env = dict(os.environ)
    env.pop("TACSIM_MUTANT", None)
    if mutant:
        env.update(TACSIM_MUTANT=mutant, TACSIM_MUTANT_LOG=log or "",
                   PYTHONPATH=os.pathsep.join(p for p in (str(SITE), env.get("PYTHONPATH", "")) if p))
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "--tb=line", "-rfE", *tests]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    return r.returncode, r.stdout + r.stderr, time.perf_counter() - t0


def _failures(output: str) -> list[str]:
    return [ln for ln in output.splitlines() if re.match(r"^(FAILED|ERROR) ", ln)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="mutants to run (default: all)")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--no-baseline", action="store_true", help="skip running the tests without a mutant first")
    args = ap.parse_args(argv)
    if args.list:
        for m in MUTANTS:
            print(f"{m.name:36s} {m.bug}  [{', '.join(m.tests)}]" + (f"  ({m.note})" if m.note else ""))
        return 0
    unknown = [n for n in args.names if n not in BY_NAME]
    if unknown:
        print(f"unknown mutant(s): {', '.join(unknown)}", file=sys.stderr)
        return 2
    chosen = [BY_NAME[n] for n in args.names] if args.names else list(MUTANTS)
    broken_tests: set[str] = set()
    if not args.no_baseline:
        tests = sorted({t for m in chosen for t in m.tests})
        rc, out, dt = _pytest(tests, None, None)
        if rc != 0:
            fails = _failures(out)
            broken_tests = {f.split()[1] for f in fails} or set(tests)
            print(f"BASELINE FAILS ({dt:.0f} s, exit {rc}): " + ("; ".join(fails) or out[-800:]), flush=True)
        else:
            print(f"baseline: the {len(tests)} tests pass without a mutant ({dt:.0f} s)", flush=True)
    results = {"caught": [], "survived": [], "unjudged": []}
    for m in chosen:
        if any(t in broken_tests or any(b.startswith(t) for b in broken_tests) for t in m.tests):
            print(f"UNJUDGED  {m.name}: its tests fail without the mutant", flush=True)
            results["unjudged"].append(m.name)
            continue
        with tempfile.NamedTemporaryFile("r", suffix=".log") as log:
            rc, out, dt = _pytest(list(m.tests), m.name, log.name)
            applied = Path(log.name).read_text().split()
        fails = _failures(out)
        if not applied:
            verdict, why = "unjudged", f"NOT APPLIED (module {m.module} never imported)"
        elif rc == 1 and fails:
            # --tb=line prints "path:line: error" for each failure: where and how the test failed.
            where = [ln for ln in out.splitlines() if re.match(r"^/\S+:\d+: ", ln)]
            verdict, why = "caught", "by " + fails[0][len("FAILED "):].split(" - ")[0] + (" at " + where[0].replace(str(ROOT) + "/", "")[:240]
                                                                    if where else "")
        elif rc == 0:
            verdict, why = "survived", "all of " + ", ".join(m.tests) + " pass"
        else:
            verdict, why = "unjudged", f"pytest exit {rc}: " + (" ".join(fails) or out.strip().splitlines()[-1][:300])
        label = {"caught": "CAUGHT  ", "survived": "SURVIVED", "unjudged": "UNJUDGED"}[verdict]
        print(f"{label}  {m.name} ({dt:.0f} s): {why}" + (f"  [{m.note}]" if m.note else ""), flush=True)
        results[verdict].append(m.name)
    n = len(chosen)
    print(f"{n} mutants: {len(results['caught'])} caught, {len(results['survived'])} survived"
          + (f" ({', '.join(results['survived'])})" if results["survived"] else "")
          + f", {len(results['unjudged'])} not judged" + (f" ({', '.join(results['unjudged'])})" if results["unjudged"] else ""))
    return 0 if not results["survived"] and not results["unjudged"] else 1


if __name__ == "__main__":
    sys.exit(main())
