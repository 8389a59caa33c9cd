"""Closed-loop evaluation: episodes of a policy in the tasks, records, resume, workers, the summary.

The unit of work is one episode, ``run_job(plan, task, episode)``: it runs in this process
(``--workers 1``) or in the factory's worker processes (``randomization.local_backend``, Ray), each of
which keeps its env and policy between episodes (the renderer's start-up, 7-12 s, is paid once per
process, an env build ~1 s once per task). The parent appends each finished episode's record to
DIR/episodes.jsonl as it arrives, so a killed run resumes at episode granularity.

An episode depends only on (policy, task, suite, seed, episode): the env's draw is
``draw_episode(suite.spec, seed, task, episode)`` as in the factory, the policy's sampling noise is
seeded with ``policy.reset(policy_seed)`` and the sensor corruptions with their own seed, both derived
from the same triple; so records do not depend on the worker count or order.
"""

from __future__ import annotations

import json
import time
from collections import OrderedDict
from dataclasses import fields
from itertools import count
from pathlib import Path

import numpy as np

from policy.eval.config import ADDED_LATER, NOT_IDENTITY, EvalConfig
from policy.eval.records import RECORDS, append_record, check_folder, read_records, run_lengths
from policy.interface import VIEWS, ObsRequirements
from tacsim.plain import to_plain

# Streams derived from (seed, task, episode) besides the draw's own: a fourth word keeps them apart.
POLICY_STREAM, CORRUPTION_STREAM = 1, 2
WORKER_MAX_EPISODES = 64  # episodes a local worker process runs before it is replaced (bounds leaks)


def derived_seed(seed: int, task: str, episode: int, stream: int) -> int:
    """A 32-bit seed for one of an episode's side streams (policy noise, corruptions)."""
    from randomization.sampling import task_key
    return int(np.random.SeedSequence([int(seed), task_key(task), int(episode), int(stream)]).generate_state(1)[0])


# -- planning (parent process) --------------------------------------------------------------------
def plan_eval(cfg: EvalConfig) -> tuple[dict, object]:
    """Resolve names (tasks, suite, sensor, policy) into the JSON plan every job receives (the sensor
    loaded once, here: ``plan["sensor"]`` holds its YAML, ``sensor_model_id`` and config).

    Returns:
        (plan, the loaded policy).

    Raises:
        ValueError (and subclasses): unknown task or suite, a suite the task cannot apply, a policy
            that cannot be loaded, a seed that overlaps the policy's training draws, an --execute beyond
            the policy's chunk, a --sensor YAML that is missing or malformed, a touch-reading policy
            trained on another sensor model.
        FileNotFoundError: a policy path that does not exist.

    A task named twice is evaluated once, and a task the policy never trained on is evaluated with a
    warning; both are said on stderr.
    """
    import sys

    import tasks  # noqa: F401  (registers the ids)
    from policy.eval.policies import load_policy, policy_identity
    from randomization.suites import load_suite
    from tasks.base import TASKS, resolve_task
    suite = load_suite(cfg.suite)
    from tacsim.gelsight.config import resolve_sensor_config, sensor_model_id
    try:  # the run's sensor, read once: the jobs get it as data (plan["sensor"]), not as a file to read again
        sensor = resolve_sensor_config(cfg.sensor)
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"--sensor: {exc}") from None
    sensor_id = sensor_model_id(sensor)
    if cfg.tasks == ("all",):
        ids = [t for t in TASKS if suite.applicable(TASKS[t])]
    else:
        ids = []
        for name in cfg.tasks:
            t = resolve_task(name)
            if not suite.applicable(TASKS[t]):
                able = [x for x in TASKS if suite.applicable(TASKS[x])]
                raise ValueError(f"suite {suite.name!r} perturbs {', '.join(suite.spec.perturb)}, which {t} cannot apply; "
                                 f"tasks that can: {', '.join(able) or 'none'}")
            if t not in ids:
                ids.append(t)
            else:
                print(f"tacsim eval: note: --task names {t} more than once; it is evaluated once", file=sys.stderr)
    policy = load_policy(cfg.policy)
    req = policy.requirements
    n_steps = int(policy.n_action_steps)
    chunk = getattr(policy, "horizon", None)  # actions a chunk holds (policy.interface.Policy)
    if cfg.execute is not None and chunk is not None and cfg.execute > int(chunk):
        raise ValueError(f"--execute {cfg.execute} is more than the {int(chunk)} actions a chunk of {cfg.policy} holds "
                         f"(it would execute {int(chunk)}); use at most {int(chunk)} (default: its n_action_steps, "
                         f"{n_steps})")
    execute = cfg.execute or n_steps
    if cfg.ensemble is not None and not getattr(policy, "targets", False):
        raise ValueError(f"--ensemble averages controller targets, and {cfg.policy} predicts env actions "
                         f"(a delta-action checkpoint, the expert or random): evaluate it without --ensemble")
    trained = sorted({str(t) for _, t, _ in (policy.training_draws or ())})
    untrained = [t for t in ids if trained and t not in trained]
    if untrained:
        print(f"tacsim eval: warning: {cfg.policy} was trained on {', '.join(trained)} only, not on "
              f"{', '.join(untrained)}: its episodes there measure transfer to an unseen task", file=sys.stderr)
    _check_seed(cfg, ids, policy)
    _check_sensor_model(cfg, policy, sensor_id)
    ident = policy_identity(cfg.policy)
    identity = {k: v for k, v in cfg.to_dict().items() if k not in NOT_IDENTITY}
    for f in fields(EvalConfig):
        if f.name in ADDED_LATER and identity.get(f.name) == f.default:
            del identity[f.name]
    if "sensor" in identity:  # another sensor than the shipped one: its content too, so an edit to that YAML is another command
        identity["sensor_model"] = sensor_id
    identity.update({"format": "tacsim-eval-1", "policy": {**ident, "name": policy.name}, "tasks": ids,
                     "suite": suite.to_dict(), "execute": execute})
    return {"config": cfg.to_dict(), "identity": identity, "tasks": ids, "suite": suite.to_dict(),
            "policy_name": policy.name, "requirements": _req_dict(req), "n_action_steps": n_steps,
            "execute": 1 if cfg.ensemble is not None else execute, "horizon": int(chunk or n_steps),
            "sensor": {"yaml": cfg.sensor, "id": sensor_id, "config": sensor.to_dict()}}, policy


def _req_dict(req: ObsRequirements) -> dict:
    return {"views": list(req.views), "camera_size": req.camera_size, "tactile": req.tactile,
            "markers": req.markers, "tactile_scale": req.tactile_scale}


def _check_sensor_model(cfg: EvalConfig, policy, now: str) -> None:
    """Refuse a touch-reading policy trained on another sensor model's images than the eval's envs render
    (`now`: sensor_model_id of --sensor, the shipped sensor by default; e.g. a corpus from before the
    calibrated optics): its tactile inputs would be out of distribution without anything saying so.
    Vision-only policies and checkpoints that recorded none pass."""
    trained = getattr(policy, "sensor_model", None)
    req = policy.requirements
    if not trained or not (req.tactile or req.markers):
        return
    if trained != now:
        which = (f"--sensor {cfg.sensor}" if cfg.sensor is not None
                 else "the shipped sensor, tacsim/gelsight/configs/gelsight_mini.yaml")
        raise ValueError(f"{cfg.policy} was trained on touch from sensor model {trained} and this eval renders "
                         f"{now} ({which}; the YAML or its calibration differs from the corpus's); evaluate with "
                         "the sensor YAML its corpus was generated with (--sensor), or retrain it on a corpus "
                         "generated now")


def _check_seed(cfg: EvalConfig, ids: list[str], policy) -> None:
    """Refuse evaluation episodes that were training episodes (same draw: same scene, same start)."""
    used = {(int(s), str(t), int(e)) for s, t, e in (policy.training_draws or ())}
    if not used:
        return
    clash = [(t, e) for t in ids for e in range(cfg.episodes) if (cfg.seed, t, e) in used]
    if not clash:
        return
    free = next(s for s in count(cfg.seed + 1) if not any((s, t, e) in used for t in ids for e in range(cfg.episodes)))
    t, e = clash[0]
    raise ValueError(f"--seed {cfg.seed} reuses {len(clash)} training episode draw(s) of this policy (e.g. {t} "
                     f"episode {e}); evaluate on unseen episodes, e.g. --seed {free}")


# -- one episode (any process) -------------------------------------------------------------------
_WORKER: dict = {"policy": None, "envs": OrderedDict()}


def _worker_policy(spec: str):
    from policy.eval.policies import load_policy
    cached = _WORKER["policy"]
    if cached is None or cached[0] != spec:
        _WORKER["policy"] = (spec, load_policy(spec))
    return _WORKER["policy"][1]


def env_spec(task: str, req: dict, video: bool, suite, placement_scale: float = 1.0, sensor: str | None = None):
    """The env an episode needs, through the episode seam (randomization.episode_env.env_spec): touch always
    (the gel's compliance is part of the physics), RGB only for the views the policy reads, at its size; all
    three when the episode is filmed; the suite's groups decide the task options as the factory's do.
    `sensor`: the eval's sensor YAML (EvalConfig.sensor; None: the shipped one)."""
    from randomization.episode_env import env_spec as episode_env_spec
    return episode_env_spec(task, suite.spec.dr, placement_scale, camera_size=int(req["camera_size"]),
                            views=tuple(VIEWS) if video else tuple(req["views"]), tactile=True,
                            tactile_scale=float(req["tactile_scale"]), sensor=sensor)


def _worker_env(task: str, req: dict, video: bool, suite, placement_scale: float = 1.0, sensor: dict | None = None):
    """This process's env for (task, cameras), kept for the next episode; at most two live (a task's
    filmed and unfilmed episodes), the least recently used closed. `sensor`: the plan's (plan_eval:
    its YAML, id and config as data, built into the env's SensorConfig without reading the file);
    None: the shipped sensor."""
    from randomization.scene_dr import SceneRandomizer
    from tacsim.gelsight.config import SensorConfig
    spec = env_spec(task, req, video, suite, placement_scale, None if sensor is None else sensor["yaml"])
    cfg, kw = spec.config, spec.task_kwargs
    # The suite's randomization groups are part of the key: an env whose scene a DR suite changed must
    # not serve a suite without a randomizer to restore it (in-process callers may switch suites).
    key = json.dumps([task, cfg.to_dict(), kw, sorted(suite.spec.dr), None if sensor is None else sensor["id"]],
                     sort_keys=True)
    envs = _WORKER["envs"]
    if key not in envs:
        while len(envs) >= 2:
            _, (old, _) = envs.popitem(last=False)
            old.close()
        nominal = None if sensor is None else SensorConfig.from_dict(sensor["config"])
        env = spec.make(nominal)
        # Only suites with domain randomization get the factory's scene randomizer: its "restore the
        # nominal values" pass is not a no-op (changeDynamics(mass=...) makes PyBullet recompute a
        # link's inertia from its collision shape, replacing the URDF's), and a nominal episode must
        # be the env's own nominal, the same as `tacsim rollout` on the same seed.
        envs[key] = (env, SceneRandomizer(env) if suite.spec.dr else None)
    envs.move_to_end(key)
    return envs[key]


def close_worker_envs() -> None:
    """Close every env this process keeps (the in-process run calls it at the end)."""
    envs = _WORKER["envs"]
    while envs:
        _, (env, _) = envs.popitem()
        env.close()


def run_job(plan: dict, task: str, episode: int) -> dict:
    """Run one evaluation episode in this process and return its record (see docs/evaluation.md)."""
    from randomization.suites import Suite
    cfg = EvalConfig(**{**plan["config"], "tasks": tuple(plan["config"]["tasks"])})
    suite = Suite.from_dict(plan["suite"])
    video = episode < cfg.video_episodes
    env, randomizer = _worker_env(task, plan["requirements"], video, suite, cfg.placement_scale, plan.get("sensor"))
    policy = _worker_policy(cfg.policy)
    video_path = Path(cfg.out) / "videos" / f"{task.split('/')[-1]}_ep{episode:04d}.mp4" if video else None
    return run_episode(env, randomizer, policy, plan, suite, task, episode, video_path)


def run_episode(env, randomizer, policy, plan: dict, suite, task: str, episode: int,
                video_path: Path | None = None) -> dict:
    """One closed-loop episode. The policy is queried once per executed chunk (``act``) and shown the
    observations in between (``observe``); it sees the corrupted observations, with the camera views it
    does not read zeroed (so filming an episode does not change what the policy sees).

    Returns:
        The episode record (JSON-serialisable).
    """
    from randomization.corruptions import CorruptionSpec, EpisodeCorruptor
    from randomization.sampling import draw_episode
    from randomization.episode_env import start_episode
    from tasks.base import TASKS
    from tasks.outcome import SUCCESS_TEST_VERSION, part_lost  # the factory's vocabulary too
    from tasks.step_facts import ENV_CONTACT_N, StepFacts
    t0 = time.perf_counter()
    cfg = plan["config"]
    seed, req, execute = int(cfg["seed"]), plan["requirements"], int(plan["execute"])
    draw = draw_episode(suite.spec, seed, task, episode)
    obs, info, applied = start_episode(env, draw, randomizer)  # the factory's seam: the same episode
    policy_seed = derived_seed(seed, task, episode, POLICY_STREAM)
    policy.reset(policy_seed)
    needs_env = bool(getattr(policy, "needs_env", False))
    history = getattr(policy, "image_history", None)  # None: every observation's images are read
    if needs_env:
        policy.attach(env)
    sc = env.sensor_config
    corruptor = EpisodeCorruptor(CorruptionSpec.from_dict(plan["suite"]["corruptions"]),
                                 derived_seed(seed, task, episode, CORRUPTION_STREAM),
                                 marker_radius_px=sc.markers.dot_radius_mm / sc.mm_per_px,
                                 wrist_rendered="wrist" in req["views"])
    hidden = [f"observation.images.{v}" for v in VIEWS if v not in req["views"]]
    max_steps = int(cfg["max_steps"] or TASKS[env.env_id].eval_max_steps)  # the experts' 2 x p95 (tasks/base.py)
    lost_after = TASKS[env.env_id].lost_part_steps if cfg.get("end_lost_part") else None
    film = None
    if video_path is not None:
        from policy.eval.video import EpisodeVideo
        film = EpisodeVideo(video_path, fps=env.config.control_hz, task=task, episode=episode)
    # Per observation, what the factory records too; the lateral error (insertion-type tasks report it) says
    # whether a failed episode missed by centimetres or by the last millimetre.
    facts = StepFacts(info)
    chunks: list[dict] = []
    from policy.family.action_space import ActionSpaceConfig, env_action
    from tacsim.obs_keys import CONTROLLER_TARGET

    queue: list[np.ndarray] = []
    to_env = None
    action_space = ActionSpaceConfig.for_controller(env.unwrapped.robot.config)

    def target_converter(entry: np.ndarray, raw_obs: dict) -> np.ndarray:
        # The controller knows its own target: read uncorrupted (corruptions model the sensors).
        return env_action(entry[:6], raw_obs[CONTROLLER_TARGET], entry[6], action_space).astype(np.float32)

    last_chunk: dict = {}
    # The gripper command each step sent (+1 open / -1 closed for a learned policy's snapped bit; the experts'
    # own values): with the gel force it says whether a dropped part was let go or slipped.
    gripper: list[float] = []
    execute_contact = cfg.get("execute_contact")
    since, contact_replans = 0, 0
    ensemble = None
    if cfg.get("ensemble") is not None:
        from policy.eval.ensemble import TemporalEnsemble
        ensemble = TemporalEnsemble(int(plan.get("horizon", execute)), float(cfg["ensemble"]))
    steps = 0
    try:
        for steps in range(1, max_steps + 1):
            seen = corruptor(obs)
            shown = dict(seen)
            for k in hidden:
                if k in shown:
                    shown[k] = np.zeros_like(shown[k])
            if needs_env:
                policy.info = info
            if not queue:
                out = policy.act(shown)
                actions = _check_actions(out.actions if out.targets is None else out.targets, policy,
                                         "targets" if out.targets is not None else "actions")
                # Targets become env actions step by step, from the controller target observed then.
                to_env = None if out.targets is None else target_converter
                if ensemble is not None:  # one entry: this step's mean of the overlapping chunks
                    ensemble.add(steps, actions)
                    actions = ensemble.target(steps)[None]
                queue = list(actions[:execute])
                since = 0
                last_chunk = {"step": steps - 1, **to_plain(out.info)}
                chunks.append(last_chunk)
            else:
                policy.observe(shown)
            if film is not None:
                film.add(seen, info, steps - 1, last_chunk)
            if film is None and history is not None:
                # The observation this step returns is read with its images only if it is one of the last
                # `history` before the next act; the others render no cameras (the physics is the same).
                env.unwrapped.render_cameras_next(len(queue) - 1 < history)
            entry = queue.pop(0)
            action = entry if to_env is None else to_env(entry, obs)
            gripper.append(round(float(action[6]), 2))
            obs, _, terminated, truncated, info = env.step(action)
            since += 1
            facts.add(info)
            if execute_contact and queue and since >= execute_contact and _f(facts.ft_force_n[-1]) > ENV_CONTACT_N:
                queue, contact_replans = [], contact_replans + 1  # in contact: plan again from what is seen now
            if terminated or truncated:
                break
            if lost_after is not None and part_lost(facts.gel_contact, lost_after, bool(info.get("released", False))):
                break  # dropped_part: the rest of the step limit would be spent beside a part on the table
    except BaseException:
        if film is not None:
            film.close(keep=False)
        raise
    if film is not None:
        # The state the episode ended in (success, the drop, the timeout) as its last frame: steps + 1 frames,
        # like `tacsim rollout`. The policy never reads this observation, so it is filmed as the env gave it
        # (uncorrupted): a corruption drawn for it would change the episode's corruption record with filming.
        film.add(obs, info, steps, last_chunk)
        film.close()
    task_obj = env.task
    perturbations = to_plain(getattr(task_obj, "applied_perturbations", {}))
    if "target" in perturbations and getattr(task_obj, "target_jump_step", None) is not None:
        # Whether the jump happened before the episode ended (a quick success never sees it).
        perturbations["target"]["jumped"] = bool(steps >= task_obj.target_jump_step)
    reached: dict[str, int] = {}
    for i, p in enumerate(facts.phase):
        reached.setdefault(p, i)
    lateral = facts.lateral_error_mm
    return {
        "task": task, "episode": int(episode), "seed": seed, "env_seed": int(draw.env_seed),
        "policy_seed": policy_seed, "suite": plan["suite"]["name"], "policy": plan["policy_name"],
        "execute": execute, "max_steps": max_steps, "placement_scale": float(cfg.get("placement_scale", 1.0)),
        "draw": to_plain(draw.to_dict()),
        "applied": {"randomization": applied, "perturbations": perturbations,
                    "corruptions": to_plain(corruptor.applied)},
        "success": bool(info["success"]), "aligned": bool(info["ever_aligned"]), "final_phase": info["phase"],
        "phases_reached": reached, "phase_per_step": facts.phase, "ft_force_per_step": [_f(x) for x in facts.ft_force_n],
        "gel_force_per_step": [_f(x) for x in facts.gel_force_n], "gripper_runs": run_lengths(gripper),
        **({"lateral_error_mm_per_step": [_f(x) for x in lateral]} if lateral is not None else {}),
        "steps": int(steps), "failure": facts.failure(), "success_test": SUCCESS_TEST_VERSION,
        **({"lost_part_steps": lost_after} if lost_after is not None else {}),
        "policy_queries": len(chunks), "contact_replans": contact_replans, "chunks": chunks, "video": str(video_path.name) if video_path else None,
        "wall_s": round(time.perf_counter() - t0, 3),
    }


def _check_actions(actions, policy, what: str = "actions") -> np.ndarray:
    a = np.asarray(actions, np.float32 if what == "actions" else np.float64)
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.shape[1] != 7 or len(a) == 0:
        raise ValueError(f"policy {policy.name!r} returned {what} of shape {np.shape(actions)}; expected (H, 7)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"policy {policy.name!r} returned non-finite {what}")
    return a


def _f(x) -> float:
    return 0.0 if x is None else round(float(x), 4)


# -- the run (parent process) ---------------------------------------------------------------------
def eval_pool(workers: int):
    """Worker processes for `run_eval(..., pool=)`: an episode's outcome depends only on (policy, task,
    suite, seed, episode), never on what a worker ran before, so one pool serves any evaluations.
    The caller closes it (`pool.close()`)."""
    from randomization.local_backend import WorkerPool
    return WorkerPool(workers, fn=run_job, max_tasks_per_child=WORKER_MAX_EPISODES)


def run_eval(cfg: EvalConfig, progress: bool = True, pool=None) -> dict:
    """Run (or resume) an evaluation; write DIR/episodes.jsonl, DIR/summary.json and DIR/summary.md.

    pool: a `randomization.local_backend.WorkerPool` of `eval_pool`, kept warm by the caller across
        several evaluations (the experiments run dozens in a row: each fresh pair of workers pays the
        renderer's set-up again). Used for --workers > 1 on the local backend; its processes, not
        cfg.workers, set the parallelism.

    Returns:
        The content of DIR/summary.json.

    Raises:
        ValueError, FileNotFoundError: bad input (see ``plan_eval``), or an --out folder that holds
            something else (``EvalFolderError``).
    """
    from tqdm import tqdm

    from policy.eval.summary import summarize, write_summary
    plan, policy = plan_eval(cfg)
    out = Path(cfg.out)
    check_folder(out, plan["identity"])
    rec_path = out / RECORDS
    wanted = {(t, e) for t in plan["tasks"] for e in range(cfg.episodes)}
    done = {(r["task"], r["episode"]) for r in read_records(rec_path)} & wanted
    todo = [(t, e) for t in plan["tasks"] for e in range(cfg.episodes) if (t, e) not in done]
    if cfg.video_episodes:
        (out / "videos").mkdir(exist_ok=True)
    t0 = time.perf_counter()
    bar = tqdm(total=len(wanted), initial=len(done), unit="ep", disable=not progress, desc="evaluating")
    wins = {"k": 0, "n": 0}

    def on_result(rec: dict) -> None:
        append_record(rec_path, rec)
        wins["k"] += rec["success"]
        wins["n"] += 1
        bar.update(1)
        bar.set_postfix(task=rec["task"].split("/")[-1], success=f"{wins['k']}/{wins['n']}")

    jobs = [(plan, t, e) for t, e in todo]
    try:
        if not jobs:
            pass  # everything was done by an earlier run: only the summary is rewritten
        elif cfg.backend == "ray":
            from randomization.ray_backend import run_with_ray
            run_with_ray(jobs, cfg.workers, on_result, fn=run_job)
        elif cfg.workers == 1:
            _WORKER["policy"] = (cfg.policy, policy)  # the one plan_eval loaded: load a checkpoint once
            try:
                for j in jobs:
                    on_result(run_job(*j))
            finally:
                close_worker_envs()
                _WORKER["policy"] = None
        elif pool is not None:
            pool.run(jobs, on_result)
        else:
            from randomization.local_backend import run_with_processes
            run_with_processes(jobs, cfg.workers, on_result, fn=run_job, max_tasks_per_child=WORKER_MAX_EPISODES)
    finally:
        bar.close()
    records = [r for r in read_records(rec_path) if (r["task"], r["episode"]) in wanted]
    summary = summarize(records, plan, seconds=time.perf_counter() - t0, new_episodes=len(jobs))
    write_summary(out, summary)
    return summary

