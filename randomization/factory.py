"""The data factory: expert episodes under randomization -> a dataset in the LeRobot v3 layout.

The unit of work is a shard (a task and a range of its episodes). `run_shard` builds an env, runs
the expert on each episode with the episode's own draw from SeedSequence(seed, task, episode),
keeps the successful demonstrations, logs the failed ones, and writes the shard atomically. The
same function runs in a local process pool or as Ray tasks; resume skips shards whose manifest
verifies, so a killed run continues where it stopped with identical episodes.
"""

from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from assets.files import write_json_atomic
from assets.versions import package_versions
from randomization.dataset import layout
from randomization.dataset.validate import lossy_camera_shards
from randomization.dataset.video import LOSSLESS_PRESETS
from randomization.dataset.writer import EpisodeRecord, clean_partial, finalize, list_manifests, shard_is_complete, write_shard
from randomization.sampling import draw_episode
from randomization.specs import RandomizationSpec
from tacsim.camera_size import DEFAULT_CAMERA_SIZE

MODES = ("full", "cmp")
# The packages whose versions a shard manifest records (a resume refuses shards made with other ones).
SHARD_PACKAGES = ("tacsim", "pybullet", "sapien", "numpy", "pyarrow", "av", "torch", "taxim")


@dataclass(frozen=True)
class GenerateConfig:
    """Everything that determines a dataset (saved in every manifest and in meta/info.json)."""

    tasks: tuple[str, ...]
    episodes: int
    out: str
    seed: int = 0
    spec: RandomizationSpec = field(default_factory=RandomizationSpec)
    mode: str = "full"
    workers: int = 1
    backend: str = "local"
    shard_size: int = 4
    camera_size: int = DEFAULT_CAMERA_SIZE
    tactile_scale: float = 1.0
    tactile_compression: str = "fast"
    cmp_views: tuple[str, ...] = ("wrist",)
    max_steps: int | None = None
    keep_failures: bool = False
    max_draws: int | None = None
    # A sensor YAML (tacsim.gelsight.config); None: the shipped GelSight Mini. Stored resolved (an
    # absolute path; the shipped YAML named explicitly is None), so two spellings are one command.
    sensor: str | None = None
    # The tasks' spread of initial placements (tasks.base.Task.placement): 1 their own ranges; smaller
    # narrows where the target sits and the hand starts, the grasp offsets still vary.
    placement_scale: float = 1.0
    # Store the touch record (randomization.dataset.touch_record): per frame, every input the sensor's
    # optics and markers got after the depth render, so the corpus can be re-touched (issue 32).
    touch_record: bool = True
    # Store the pose record (randomization.dataset.pose_record): per frame, every drawing entity's and view
    # camera's pose (with visibilities and free colours), so the cameras can be re-rendered (issue 32).
    pose_record: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", tuple(self.tasks))
        from tasks.base import check_placement_scale
        check_placement_scale(self.placement_scale)
        # The command's sensor, loaded once here (the shipped one when None) and handed to every env,
        # manifest and meta/info.json of this process by sensor_config(); the path stays the record.
        path, sensor = _resolve_sensor(self.sensor)
        object.__setattr__(self, "sensor", path)
        object.__setattr__(self, "_sensor_config", sensor)
        if not self.tasks:
            raise ValueError("name at least one task (--task NAME or --task all)")
        twice = sorted({t for t in self.tasks if self.tasks.count(t) > 1})
        if twice:  # the same draws twice: byte-identical episodes that could sit on both sides of a split
            raise ValueError(f"--task names {', '.join(twice)} twice; name each task once")
        if not isinstance(self.episodes, int) or self.episodes < 1:
            raise ValueError(f"--episodes must be a positive integer, got {self.episodes!r}")
        if self.mode not in MODES:
            raise ValueError(f"--mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.backend not in ("local", "ray"):
            raise ValueError(f"--backend must be local or ray, got {self.backend!r}")
        if self.workers < 1 or self.shard_size < 1:
            raise ValueError("--workers and shard size must be >= 1")
        if self.tactile_compression not in LOSSLESS_PRESETS:
            raise ValueError(f"--tactile-compression must be one of {', '.join(LOSSLESS_PRESETS)}, "
                             f"got {self.tactile_compression!r}")
        for v in self.cmp_views:
            if v not in ("base", "side", "wrist"):
                raise ValueError(f"unknown camera view {v!r}; use base, side, wrist")
        if self.max_steps is not None and (not isinstance(self.max_steps, int) or self.max_steps < 1):
            raise ValueError(f"--max-steps must be a positive integer, got {self.max_steps!r}")
        if self.max_draws is not None and (not isinstance(self.max_draws, int) or self.max_draws < self.episodes):
            raise ValueError(f"--max-draws must be an integer >= --episodes ({self.episodes}), got {self.max_draws!r}")
        try:  # the env's own checks (sizes), here, before a folder is made: not in the first shard
            self.env_config()
        except ValueError as exc:
            raise ValueError(str(exc).replace("EnvConfig.tactile_scale", "--tactile-scale")
                             .replace("EnvConfig.camera_height", "--camera-size")) from None

    def env_choices(self) -> dict:
        """This command's cameras and touch, as randomization.episode_env.env_spec takes them."""
        views = ("base", "side", "wrist") if self.mode == "full" else self.cmp_views
        return {"camera_size": self.camera_size, "views": views, "cameras": True, "tactile": True,
                "tactile_scale": self.tactile_scale, "sensor": self.sensor}

    def env_config(self):
        """The tasks.env.EnvConfig every shard's env is built with (make_env's, any task)."""
        from tasks.env import EnvConfig
        return EnvConfig.square(**self.env_choices())

    def sensor_config(self):
        """The nominal (unscaled, unrandomized) sensor config every episode starts from (resolved once,
        when this config was built: tacsim.gelsight.config.resolve_sensor_config of `sensor`)."""
        return self._sensor_config

    @property
    def draw_budget(self) -> int:
        """Draws per task at most. --episodes N means N kept demonstrations: failed draws are replaced
        by further draws, up to 2N + 5 by default (--max-draws); with keep_failures every draw is kept,
        so N draws."""
        if self.keep_failures:
            return self.episodes
        return self.max_draws if self.max_draws is not None else 2 * self.episodes + 5

    def to_dict(self) -> dict:
        d = asdict(self)
        d["spec"] = self.spec.to_dict()
        return d


def _resolve_sensor(path: str | None):
    """(the path as stored: absolute, or None for the shipped YAML; the loaded SensorConfig). A bad one
    is refused here, before any shard runs, with what was wrong."""
    from tacsim.gelsight.config import resolve_sensor_config, sensor_yaml_option
    stored = sensor_yaml_option(path)
    try:
        return stored, resolve_sensor_config(stored)
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"--sensor: {exc}") from None


@dataclass(frozen=True)
class ShardPlan:
    shard: int
    task: str
    task_index: int
    episodes: tuple[int, ...]        # per-task draw numbers (seed stream indices)
    first_global_episode: int        # provisional episode_index of the first one (finalize numbers 0..N-1)


PROVISIONAL_STRIDE = 1_000_000  # draws per task can never reach it (a budget is a few times N)


def plan_round(cfg: GenerateConfig, first_shard: int, draws: dict[str, range]) -> list[ShardPlan]:
    """Shards for the given draws of each task, numbered from `first_shard` in task order.

    Provisional episode indices are task_index * PROVISIONAL_STRIDE + draw: unique and the same in every
    run and resume, whatever the draw budget; `finalize` renumbers the kept episodes 0..N-1 in (task,
    draw) order."""
    plans, shard = [], first_shard
    for ti, task in enumerate(cfg.tasks):
        r = draws.get(task)
        if not r:
            continue
        for start in range(r.start, r.stop, cfg.shard_size):
            eps = tuple(range(start, min(start + cfg.shard_size, r.stop)))
            plans.append(ShardPlan(shard, task, ti, eps, ti * PROVISIONAL_STRIDE + start))
            shard += 1
    return plans


def plan_shards(cfg: GenerateConfig) -> list[ShardPlan]:
    """The first round: draws 0..N-1 of every task (all of them when no expert fails)."""
    return plan_round(cfg, 0, {t: range(0, cfg.episodes) for t in cfg.tasks})


def next_draws(cfg: GenerateConfig, kept: dict[str, int], drawn: dict[str, int]) -> dict[str, range]:
    """The next round: for every task short of N kept demonstrations, as many further draws as it is short,
    within the draw budget. Depends only on earlier rounds' outcomes, which are deterministic, so a
    resumed run plans the same shards."""
    out = {}
    for t in cfg.tasks:
        need = cfg.episodes - kept[t]
        if need > 0 and drawn[t] < cfg.draw_budget:
            out[t] = range(drawn[t], min(drawn[t] + need, cfg.draw_budget))
    return out


WORKER_MAX_SHARDS = 16  # shards a worker process runs before it is replaced
ENV_CONTACT_N = 0.05  # N: held object on the environment, above PyBullet's resting-contact jitter


def features_for(cfg: GenerateConfig, env) -> list[layout.Feature]:
    from tasks.env import CONTROLLER_TARGET
    h = w = cfg.camera_size
    th, tw = env.observation_space["observation.tactile.image"].shape[:2]
    n_markers = env.observation_space["observation.tactile.markers"].shape[0]
    views = ("base", "side", "wrist") if cfg.mode == "full" else cfg.cmp_views
    feats = [layout.Feature("observation.state", "float32", (7,), ("x", "y", "z", "rx", "ry", "rz", "gripper")),
             # In every mode: the policy's labels and its preload state are made from it (issue 30).
             layout.Feature(CONTROLLER_TARGET, "float32", (6,), ("x", "y", "z", "rx", "ry", "rz")),
             layout.Feature("action", "float32", (7,), ("dx", "dy", "dz", "drx", "dry", "drz", "gripper")),
             layout.Feature("observation.previous_action", "float32", (7,)),
             layout.Feature("phase", "int64", (1,)),
             layout.Feature("contact", "int64", (1,)),
             layout.Feature("contact.environment", "int64", (1,)),
             layout.Feature("observation.tactile.normal_force", "float32", (1,))]
    if cfg.mode == "full":
        # Flat, x and y interleaved (LeRobot reads a 2-D shape as nested lists): layout.Feature.
        feats += [layout.Feature("observation.tactile.markers", "float32", (2 * n_markers,),
                                 layout.xy_names("marker", n_markers)),
                  layout.Feature("next.success", "int64", (1,))]
    feats += [layout.Feature(f"observation.images.{v}", "video", (h, w, 3)) for v in views]
    feats.append(layout.Feature("observation.tactile.image", "video", (th, tw, 3)))
    return feats


def shard_versions(sensor=None) -> dict:
    """What made a shard besides its command: package versions, and the sensor model (the content of
    the command's sensor YAML and its calibration's source, `sensor_model_id`): the YAML's path is in
    the command, but an edit to the file or another `taxim` changes the touch images without it.

    Args:
        sensor: the sensor config the shard's touch is rendered with; None: the shipped sensor.
    """
    from tacsim.gelsight.config import sensor_model_id

    return {"python": platform.python_version(), **package_versions(SHARD_PACKAGES),
            "sensor_model": sensor_model_id(sensor)}


def make_env(cfg: GenerateConfig, task: str):
    """A shard's env for `task`: the episode seam's (randomization.episode_env.env_spec) with the command's sensor."""
    from randomization.episode_env import env_spec
    return env_spec(task, cfg.spec.dr, cfg.placement_scale, **cfg.env_choices()).make(cfg.sensor_config())


def episode_sensor_config(cfg: GenerateConfig, draw_values: dict):
    """The sensor config an episode of this command ran with: the command's sensor at its tactile
    scale (the env's), with the episode's tactile draw applied (EpisodeDraw.values; apply_draw)."""
    from randomization.sensor_dr import randomized_sensor_config
    from tasks.env import scaled_sensor_config
    return randomized_sensor_config(scaled_sensor_config(cfg.sensor_config(), cfg.tactile_scale),
                                    draw_values.get("tactile"))


def apply_draw(env, draw, scene_randomizer) -> tuple[dict, list[str]]:
    """Apply what the factory itself can (tactile sensor, visual and physical randomization) and
    return the reset options that carry the rest of the draw (perturbations, clearance) to the task,
    plus the names of what was applied here."""
    from randomization.sensor_dr import randomized_sensor_config
    applied = scene_randomizer.apply(draw.values)
    sensor = env.robot.sensor
    base = env.sensor_config
    if sensor is not None and base is not None:
        sensor.set_config(randomized_sensor_config(base, draw.values.get("tactile")))
        if draw.values.get("tactile"):
            applied.append("tactile")
    return {"randomization": draw.values}, applied


def run_episode(env, cfg: GenerateConfig, plan: ShardPlan, ep: int, scene_randomizer=None, scene_recorder=None):
    """One expert episode. Returns (EpisodeRecord or None, summary dict).

    scene_recorder: the env's tacsim.scene_record.SceneRecorder for the pose record (made here when
    cfg.pose_record and none is given)."""
    from randomization.dataset import pose_record, touch_record
    from randomization.scene_dr import SceneRandomizer
    from tasks.base import MAX_STEPS
    from tasks.env import CONTROLLER_TARGET
    draw = draw_episode(cfg.spec, cfg.seed, plan.task, ep)
    scene_randomizer = scene_randomizer or SceneRandomizer(env)
    options, applied = apply_draw(env, draw, scene_randomizer)
    obs, info = env.reset(seed=draw.env_seed, options=options)
    # What the task itself applied from options["randomization"] (perturbations, clearance).
    applied += list(getattr(env.task, "applied_randomization", []))
    expert = env.expert()
    max_steps = cfg.max_steps or MAX_STEPS[env.env_id]
    views = ("base", "side", "wrist") if cfg.mode == "full" else cfg.cmp_views
    rec: dict[str, list] = {k: [] for k in ("observation.state", CONTROLLER_TARGET, "action",
                                            "observation.previous_action", "phase", "contact", "contact.environment",
                                            "observation.tactile.normal_force", "observation.tactile.markers", "next.success",
                                            "observation.tactile.image", *[f"observation.images.{v}" for v in views])}
    prev = np.zeros(7, np.float32)
    touching = []
    touch = [] if cfg.touch_record and env.robot.sensor is not None else None
    scene = [] if cfg.pose_record and env.world.scene is not None else None
    if scene is not None and scene_recorder is None:
        from tacsim.scene_record import SceneRecorder
        scene_recorder = SceneRecorder(env.world, env.cameras)

    def record(obs, info, action, prev):
        if touch is not None:  # what the sensor's optics were given for this observation, as stored
            touch.append(touch_record.encode(env.touch_record))
        if scene is not None:  # what this observation's cameras were shown (poses mirrored by _observe)
            scene.append(scene_recorder.capture())
        rec["observation.state"].append(obs["observation.state"])
        # The target before `action` is applied, as the env observed it: frame t+1's is where frame t's
        # action moved it (up to the controller's clamp), and minus the state it is the preload.
        rec[CONTROLLER_TARGET].append(obs[CONTROLLER_TARGET])
        rec["action"].append(action)
        rec["observation.previous_action"].append(prev)
        rec["phase"].append([info["phase_index"]])
        rec["contact"].append([int(info["tactile_in_contact"])])
        # The held object (or tool) touching the world, not the gel: the grasped object presses
        # on the gel in almost every frame, so "in contact versus free space" is defined by this.
        rec["contact.environment"].append([int(info.get("ft_force_n", 0.0) > ENV_CONTACT_N)])
        rec["observation.tactile.normal_force"].append([info["tactile_normal_force_n"]])
        rec["observation.tactile.markers"].append(obs["observation.tactile.markers"])
        rec["observation.tactile.image"].append(obs["observation.tactile.image"])
        for v in views:
            rec[f"observation.images.{v}"].append(obs[f"observation.images.{v}"])

    for _ in range(max_steps):
        action = np.asarray(expert.act(obs, info), np.float32)
        record(obs, info, action, prev)
        obs, _, terminated, truncated, info = env.step(action)
        rec["next.success"].append([int(info["success"])])
        touching.append(bool(info["gel_contact"]))
        prev = action
        if terminated or truncated:
            break
    # The final observation is stored too, so the saved labels reach the state the episode ended in
    # (phase "success", the seated part's touch) rather than stopping one step short of it. Its action
    # holds still: zero pose deltas, the gripper command kept (the action's gripper is absolute).
    hold = np.zeros(7, np.float32)
    hold[6] = prev[6]
    record(obs, info, hold, prev)
    rec["next.success"].append([int(info["success"])])
    from tasks.outcome import SUCCESS_TEST_VERSION, failure_reason
    success = bool(info["success"])
    summary = {"episode": ep, "task": plan.task, "success": success, "steps": len(touching), "applied": applied,
               "unstable": bool(info.get("unstable", False)), "final_phase": info["phase"], "draw": draw.to_dict(),
               "failure": failure_reason(info, touching), "success_test": SUCCESS_TEST_VERSION}
    if not success and not cfg.keep_failures:
        return None, summary
    if cfg.mode == "cmp":
        for k in ("observation.tactile.markers", "next.success"):
            rec.pop(k)
    frames = {k: np.asarray(v) for k, v in rec.items()}
    meta = {"success": success, "task": plan.task, "draw": draw.to_dict(), "applied": applied,
            "steps": summary["steps"]}
    if not success:
        meta["failure"] = summary["failure"]  # --keep-failures: stored, flagged
    poses = None if scene is None else pose_record.PoseTrack(scene_recorder.layout, np.stack(scene))
    return EpisodeRecord(plan.first_global_episode + ep - plan.episodes[0], plan.task_index,
                         env.task.instruction, frames, meta, draw_index=ep, touch=touch, poses=poses), summary


def run_shard(cfg_dict: dict, plan_dict: dict) -> dict:
    """Run one shard end to end (in any process). Returns a small summary; writes the shard."""
    cfg = config_from_dict(cfg_dict)
    plan = ShardPlan(**{**plan_dict, "episodes": tuple(plan_dict["episodes"])})
    root = Path(cfg.out)
    t0 = time.perf_counter()
    from randomization.scene_dr import SceneRandomizer
    env = make_env(cfg, plan.task)
    try:
        records, summaries = [], []
        randomizer = SceneRandomizer(env)
        recorder = None
        if cfg.pose_record and env.world.scene is not None:
            from tacsim.scene_record import SceneRecorder
            recorder = SceneRecorder(env.world, env.cameras)
        for ep in plan.episodes:
            rec, s = run_episode(env, cfg, plan, ep, randomizer, recorder)
            summaries.append(s)
            if rec is not None:
                records.append(rec)
        feats = features_for(cfg, env)
    finally:
        env.close()
    failed = [s for s in summaries if not s["success"]]
    write_shard(root, plan.shard, records, feats, env.config.control_hz, {
        "task": plan.task, "task_index": plan.task_index, "planned_episodes": list(plan.episodes), "failed": failed,
        "seeds": {"global_seed": cfg.seed, "episode_seeds": [s["draw"]["env_seed"] for s in summaries]},
        "versions": shard_versions(cfg.sensor_config()), "config": cfg.to_dict(), "seconds": time.perf_counter() - t0,
    }, tactile_compression=cfg.tactile_compression)
    return {"shard": plan.shard, "episodes": len(records), "failed": len(failed),
            "frames": sum(r.length for r in records), "seconds": time.perf_counter() - t0}


def config_from_dict(d: dict) -> GenerateConfig:
    d = dict(d)
    d["spec"] = RandomizationSpec.from_dict(d["spec"])
    for k in ("tasks", "cmp_views"):
        d[k] = tuple(d[k])
    return GenerateConfig(**d)


# Not part of a command's identity: where the folder is (a `cd`, a move, an absolute path or a trailing
# slash spell the same run differently) and how it is run (2 workers or Ray give the same episodes
# as 1, tested), so a run started one way resumes another.
NOT_IDENTITY = ("out", "workers", "backend", "max_draws")
# Fields added to GenerateConfig after datasets were written: a stored config without them had these values.
ADDED_FIELDS = {"keep_failures": False, "max_draws": None, "sensor": None, "placement_scale": 1.0, "touch_record": False,
                "pose_record": False}


def _identity(config: dict) -> dict:
    return {k: v for k, v in {**ADDED_FIELDS, **config}.items() if k not in NOT_IDENTITY}


def _budget(config: dict) -> int:
    """The draw budget a stored command ran with (GenerateConfig.draw_budget of it)."""
    return config_from_dict({**ADDED_FIELDS, **config}).draw_budget


def _check_out_dir(cfg: GenerateConfig) -> None:
    """A folder from another command must not be mixed into: compare the stored command's content
    (tasks, counts, spec, sizes, seed, mode, ...), the package versions that wrote its shards and whether
    they record the streams this factory records."""
    import json

    from tasks.env import CONTROLLER_TARGET
    want = _identity(json.loads(json.dumps(cfg.to_dict())))  # as stored: tuples become lists
    versions = json.loads(json.dumps(shard_versions(cfg.sensor_config())))
    marker = Path(cfg.out) / OWNER_MARKER
    started = [{"config": json.loads(marker.read_text())["tacsim_generate"]}] if marker.is_file() else []
    manifests = list_manifests(Path(cfg.out))
    for m in started + manifests:
        stored = m.get("config")
        if stored and _identity(stored) != want:
            stored = _identity(stored)
            diff = sorted(k for k in stored.keys() | want.keys() if stored.get(k) != want.get(k))
            what = "holds shards of" if manifests else "was started by (no shard finished: a run killed early)"
            raise ValueError(f"{cfg.out} {what} a different generate command (differs in {', '.join(diff)}); "
                             "use another --out, or the same arguments to resume")
        if stored and _budget(stored) > cfg.draw_budget:
            # A larger budget only adds later draws; a smaller one would leave shards the plan no longer has.
            raise ValueError(f"{cfg.out} was started with --max-draws {_budget(stored)}; resume it with at least "
                             "that many (a larger budget adds draws, a smaller one cannot take any back)")
        have = m.get("versions")
        if have and have != versions:
            diff = sorted(k for k in have.keys() | versions.keys() if have.get(k) != versions.get(k))
            shown = ", ".join(f"{k} {have.get(k)} (now {versions.get(k)})" for k in diff)
            raise ValueError(f"{cfg.out} holds shards written with other package versions or another sensor model: "
                             f"{shown}; mixing them would "
                             "give a dataset whose episodes differ in how they were made: use another --out, or "
                             "resume with those versions")
    if any(CONTROLLER_TARGET not in m.get("features", {}) for m in manifests):
        # The same command and versions, older code: resumed, its finished shards would be kept beside new
        # ones that record the target, a corpus LeRobot cannot load (validate names it).
        raise ValueError(f"{cfg.out} holds shards made before {CONTROLLER_TARGET} was recorded (issue 30); use "
                         "another --out (new shards would record it, these do not)")
    if lossy_camera_shards(manifests):
        # Resumed, its lossy camera shards would sit beside lossless ones: a corpus that trains on two kinds
        # of pixels (validate notes it).
        raise ValueError(f"{cfg.out} holds shards whose camera video is lossy H.264 (made before issue 30); use "
                         "another --out (new shards store lossless camera video, these do not)")


# Written first into a new output folder: from then on the folder is tacsim's, even before its first
# shard's manifest lands (a run killed that early leaves data files that the rerun overwrites).
OWNER_MARKER = "meta/tacsim-generate.json"


def _claim_out_dir(cfg: GenerateConfig) -> None:
    """Refuse a folder tacsim did not write: only a missing or empty folder, or one holding this
    factory's own shards (or its marker), may be written into. Nothing else is ever overwritten: a
    LeRobot dataset uses the same file names as ours."""
    import json

    from assets.outputs import check_out_dir
    root = Path(cfg.out)
    ours = root.is_dir() and ((root / OWNER_MARKER).is_file() or bool(list_manifests(root)))
    if not ours:
        check_out_dir(root, writer="of no tacsim dataset")
    try:
        root.mkdir(parents=True, exist_ok=True)
        if not (root / OWNER_MARKER).is_file():
            write_json_atomic(root / OWNER_MARKER, {"tacsim_generate": json.loads(json.dumps(cfg.to_dict()))})
    except OSError as exc:
        raise ValueError(f"cannot write --out {root}: {exc.strerror or exc}; choose a writable folder") from None


class NotEnoughDemonstrations(ValueError):
    """A task's expert failed so often that the draw budget ran out before N demonstrations were kept."""


def _run_jobs(cfg: GenerateConfig, plans: list[ShardPlan], on_result, pool=None) -> None:
    """One round's shards: in this process (1 worker), in `pool` (the local backend's WorkerPool, kept
    across rounds so later rounds find warm workers), or as Ray tasks."""
    jobs = [(cfg.to_dict(), asdict(p)) for p in plans]
    if not jobs:
        return
    if cfg.backend == "ray":
        from randomization.ray_backend import run_with_ray
        run_with_ray(jobs, cfg.workers, on_result, fn=run_shard)
    elif pool is None:
        for j in jobs:
            on_result(run_shard(*j))
    else:
        pool.run(jobs, on_result)


def generate(cfg: GenerateConfig, progress: bool = True) -> dict:
    """Run (or resume) every shard, then finalize. Returns the final summary.

    `cfg.episodes` is the number of demonstrations kept per task: shards are run in rounds, the first
    over draws 0..N-1, each later one over as many further draws as a task is still short (failed
    expert episodes are logged in the manifests, not stored), up to `cfg.draw_budget` draws.

    A run that stops (an error, Ctrl-C) before its first shard is finished takes back what it wrote
    into a new or empty folder: a refused command leaves nothing behind.

    Raises:
        NotEnoughDemonstrations: a task still short after its budget (the dataset is finalized with
            what was kept first, so it is valid and resumable with a larger --max-draws).
    """
    root = Path(cfg.out)
    if root.is_dir():
        _check_out_dir(cfg)  # another tacsim command's folder: refused by what differs
    # What this run may take back: the folders it creates, or the entries it adds to an empty folder
    # (one with only empty sub-folders; _claim_out_dir refuses anything else that is not its own).
    created, before = None, None
    if not root.exists():
        created = root.absolute()
        while not created.parent.exists():
            created = created.parent
    elif root.is_dir() and not (root / OWNER_MARKER).is_file() and not list_manifests(root):
        before = set(root.rglob("*"))
    _claim_out_dir(cfg)
    try:
        return _generate(cfg, root, progress)
    except BaseException:
        if (created or before is not None) and not list_manifests(root):
            _take_back(root, created, before)
        raise


def _take_back(root: Path, created: Path | None, before: set[Path] | None) -> None:
    """Remove what a run that finished no shard wrote: the folder it created (and any parents it made),
    or what it added to a folder that held only `before`."""
    import shutil
    if created is not None:
        shutil.rmtree(created, ignore_errors=True)
        return
    for p in sorted(set(root.rglob("*")) - before, key=lambda q: len(q.parts), reverse=True):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


def _generate(cfg: GenerateConfig, root: Path, progress: bool) -> dict:
    from tqdm import tqdm

    from randomization.dataset.info import failures_by_task
    from randomization.dataset.manifest import load_manifest
    clean_partial(root)
    t0 = time.perf_counter()
    bar = tqdm(total=cfg.episodes * len(cfg.tasks), unit="ep", disable=not progress, desc="generating")
    stats = {"episodes": 0, "failed": 0, "frames": 0}
    kept = {t: 0 for t in cfg.tasks}
    drawn = {t: 0 for t in cfg.tasks}

    def on_result(r: dict) -> None:
        for k in stats:
            stats[k] += r[k]
        bar.update(r["episodes"])
        postfix = {"failed": stats["failed"]}
        if stats["frames"]:  # no rate to show until a shard has kept frames
            postfix["frames/s"] = f"{stats['frames'] / (time.perf_counter() - t0):.1f}"
        bar.set_postfix(postfix)

    pool = None
    if cfg.backend == "local" and cfg.workers > 1:
        from randomization.local_backend import WorkerPool
        pool = WorkerPool(cfg.workers, run_shard, max_tasks_per_child=WORKER_MAX_SHARDS)
    try:  # the bar closes before an error or Ctrl-C propagates, so the CLI's message is the last line
        draws, next_shard = {t: range(0, cfg.episodes) for t in cfg.tasks}, 0
        while draws:
            plans = plan_round(cfg, next_shard, draws)
            next_shard += len(plans)
            done = [p for p in plans if shard_is_complete(root, p.shard)]
            bar.update(sum(len(load_manifest(root, layout.manifest_path(p.shard))["episodes"]) for p in done))
            _run_jobs(cfg, [p for p in plans if p not in done], on_result, pool)
            for p in plans:
                m = load_manifest(root, layout.manifest_path(p.shard))
                kept[p.task] += len(m["episodes"])
                drawn[p.task] = max(drawn[p.task], p.episodes[-1] + 1)
            draws = next_draws(cfg, kept, drawn)
    finally:
        bar.close()
        if pool is not None:
            pool.close()  # after an exception the pool has already stopped its workers
    from tacsim.gelsight.config import sensor_model_id

    sensor = cfg.sensor_config()
    info = finalize(root, {"tacsim_generate": cfg.to_dict(),
                           "tacsim_sensor": {"id": sensor_model_id(sensor), "config": sensor.to_dict()}})
    manifests = list_manifests(root)
    failures = failures_by_task(manifests)
    summary = {"episodes": info["total_episodes"], "frames": info["total_frames"],
               "failed": sum(sum(r.values()) for r in failures.values()), "kept": kept, "draws": drawn,
               "failures": failures, "seconds": round(time.perf_counter() - t0, 2), "out": str(root),
               "mode": cfg.mode, "new_episodes": stats["episodes"], "new_frames": stats["frames"]}
    short = [t for t in cfg.tasks if kept[t] < cfg.episodes]
    if short:
        def why(t):
            reasons = ", ".join(f"{n} {r}" for r, n in sorted(failures.get(t, {}).items()))
            return f"{t}: {kept[t]} of {cfg.episodes} kept after {drawn[t]} draws ({reasons or 'no failures logged'})"
        raise NotEnoughDemonstrations(
            "the expert failed too often: " + "; ".join(why(t) for t in short) + f". The dataset in {root} holds "
            f"what was kept ({info['total_episodes']} episodes, valid); rerun with a larger --max-draws (now "
            f"{cfg.draw_budget}) to add draws, or --keep-failures to store failed episodes flagged")
    return summary
