"""Oracle checks of the policy action space (issue 30): the scripted experts driven through it.

``record_expert`` records an expert episode; ``replay_through_interface`` replays a recording open loop through the
policy data path; ``expert_through_interface`` runs the expert closed loop through the old (delta) or the new
(target) interface with an injected error (``bench/bench_policy.py interface``); ``OraclePolicy`` is the expert's
own labels as a ``policy.interface.Policy`` answering with targets, run by the evaluator in closed loop (the oracle
test of the whole policy data path: ``bench/bench_policy.py oracle``, tests/policy/family/test_oracle.py).
"""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, replace

import numpy as np

from policy.family import action_space as A
from policy.family.action_space import (EXACT_M, NORM_CLIP, ActionSpaceConfig, GripperSnap, chunk_targets,
                                        env_action, normalize, policy_targets, pose_vector, preload, relative_pose,
                                        target_pose, unnormalize)
from policy.interface import ObsRequirements, PolicyOutput
from tacsim.obs_keys import CONTROLLER_TARGET


# -- oracle replay (needs an env) --------------------------------------------------------------------
@dataclass
class ExpertRecording:
    """One scripted-expert episode, per control step t (arrays of length T).

    Attributes:
        seed, options: the reset that produced it.
        tcp: (T, 6) TCP pose before step t's action (``robot.tcp_pose()``).
        state: (T, 7) the observed state before step t's action (``observation.state``).
        target: (T, 6) controller target after step t's action (``robot.target``).
        gripper_cmd: (T,) the action's gripper command a[6].
        action: (T, 7) the expert's env action.
        success: the episode's last ``info["success"]``.
        controller_target: (T, 6) ``observation.controller_target`` before step t's action (float32, as a dataset
            records it): with ``action``, what ``frame_labels`` reads.
    """

    seed: int
    options: dict | None
    tcp: np.ndarray
    state: np.ndarray
    target: np.ndarray
    gripper_cmd: np.ndarray
    action: np.ndarray
    success: bool
    controller_target: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.tcp)

    def chunks(self, horizon: int, frame: str = "base", query_steps=None) -> np.ndarray:
        """(Q, H, 7) policy targets of chunks queried at ``query_steps`` (default: every step)."""
        q = np.arange(len(self)) if query_steps is None else query_steps
        return chunk_targets(self.tcp, self.target, self.gripper_cmd, q, horizon, frame)


def record_expert(env, seed: int, options: dict | None = None) -> ExpertRecording:
    """Run the env's scripted expert for one episode (until terminated or truncated) and record it.

    Args:
        env: a tacsim env (``tasks.make``; its time limit ends the episode).
        seed, options: passed to ``env.reset``.
    """
    robot = env.unwrapped.robot
    obs, info = env.reset(seed=seed, options=options)
    expert = env.unwrapped.expert()
    rows = {k: [] for k in ("tcp", "state", "target", "action", "controller_target")}
    done = False
    while not done:
        rows["tcp"].append(pose_vector(robot.tcp_pose()))
        rows["state"].append(np.asarray(obs["observation.state"], np.float64))
        rows["controller_target"].append(np.asarray(obs[CONTROLLER_TARGET], np.float32))
        a = np.asarray(expert.act(obs, info), np.float32)
        obs, _, terminated, truncated, info = env.step(a)
        rows["target"].append(pose_vector(robot.target))
        rows["action"].append(a.astype(np.float64))
        done = terminated or truncated
    arr = {k: np.array(v) for k, v in rows.items()}
    return ExpertRecording(seed=seed, options=options, tcp=arr["tcp"], state=arr["state"], target=arr["target"],
                           gripper_cmd=arr["action"][:, 6].copy(), action=arr["action"], success=bool(info["success"]),
                           controller_target=arr["controller_target"])


def replay_through_interface(env, recorded: ExpertRecording, cfg: ActionSpaceConfig | None = None, chunk: int = 16,
                             execute: int = 8, stats: tuple[np.ndarray, np.ndarray] | None = None,
                             action_dtype=np.float32, max_steps: int | None = None) -> dict:
    """Replay a recorded expert episode on a fresh reset of its seed through the policy data path.

    Every ``execute`` steps a chunk of ``chunk`` policy targets is built from the recording, expressed
    against the TCP recorded at that step (the training label), optionally normalised and de-normalised with
    ``stats`` (q01, q99 of the 7-d targets), and mapped back through the TCP *observed* in the replay at that
    step (what a runtime has); each executed entry becomes the env action from the controller target read at
    that step (``env_action``), the gripper through ``GripperSnap``.

    What it shows is the data path, not the success. Contact in this simulation depends on the last bit of the
    commands: the expert's recorded actions replayed with one component changed by 1e-12 at a step in contact
    move the TCP by more than 1 um at the next step and by millimetres later, and flip PegInHole's success
    (seed 6000, physics only). ``env_action`` reproduces the recorded targets to ~1e-13 m, not the recorded
    actions bit for bit (where the env clamped the expert's step, the action that reaches the clamped target is
    a different, smaller one), so an open-loop replay's success is the same coin flip in either frame. Frame
    ``"base"`` commands the recorded targets whatever the TCP does; ``"tcp"`` re-anchors every chunk on the
    observed TCP, so once the TCP has left the recorded path the targets follow it (a policy closes that loop
    from what it sees; a replay cannot). ``expert_through_interface`` is the closed-loop check.

    Args:
        env: the env the recording was made in (same task and config).
        recorded: from ``record_expert``.
        cfg: action space (frame, gripper thresholds, scaling); default ``ActionSpaceConfig()``.
        chunk, execute: H and the entries executed before the next query.
        stats: (q01, q99) per target dimension, or None to skip the normalisation round trip.
        action_dtype: of the env actions: float32 as a runtime emits them (the env's action space), float64
            to keep the float32 rounding of the actions (~1e-9 m of target) out of the replay.
        max_steps: stop after this many steps (default: the recording's length).

    Returns:
        {"success", "expert_success", "steps", "expert_steps", "max_target_error_mm" (replay's controller target
        against the recorded one, any step), "max_target_error_deg", "max_tcp_error_mm" (the TCP against the
        recorded one: in frame "base" the targets match even where the physics went elsewhere), "first_divergence_step" (the first step whose
        target is more than 1 um off the recorded one; None: never), "norm_max_error" (largest |de-normalised -
        label| over the executed entries: 0 where a dimension is constant), "norm_clipped" (entries the
        normalisation's clip changed), "gripper_changes"}.
    """
    cfg = cfg or ActionSpaceConfig.for_controller(env.unwrapped.robot.config)
    robot = env.unwrapped.robot
    obs, info = env.reset(seed=recorded.seed, options=recorded.options)
    snap = GripperSnap(cfg)
    n = len(recorded) if max_steps is None else min(len(recorded), max_steps)
    err_p, err_r, err_tcp, norm_err, clipped, changes, last_bit = 0.0, 0.0, 0.0, 0.0, 0, 0, None
    step, done, entries, reference, diverged = 0, False, None, None, None
    while step < n and not done:
        j = step % execute
        if j == 0:
            labels = recorded.chunks(chunk, cfg.frame, [step])[0]
            entries = labels
            if stats is not None:
                z = normalize(labels, *stats)
                clipped += int(np.sum(np.abs(z[:execute]) >= NORM_CLIP))
                entries = unnormalize(z, *stats)
            norm_err = max(norm_err, float(np.max(np.abs(entries[:execute] - labels[:execute]))))
            reference = np.asarray(obs["observation.state"][:6], np.float64)  # the observed TCP at the query
        desired = target_pose(reference, entries[j], cfg.frame)
        bit = snap(entries[j, -1])
        changes += int(last_bit is not None and bit != last_bit)
        last_bit = bit
        a = env_action(desired, pose_vector(robot.target), bit, cfg).astype(action_dtype)
        obs, _, terminated, truncated, info = env.step(a)
        d = relative_pose(recorded.target[step], pose_vector(robot.target))
        err_p = max(err_p, float(np.linalg.norm(d[:3])))
        err_r = max(err_r, float(np.linalg.norm(d[3:])))
        if diverged is None and err_p > EXACT_M:
            diverged = step
        step += 1
        if step < n:  # the TCP the recording observed before its next action
            err_tcp = max(err_tcp, float(np.linalg.norm(robot.tcp_pose().p - recorded.tcp[step, :3])))
        done = terminated or truncated
    return {"success": bool(info["success"]), "expert_success": recorded.success, "steps": step, "expert_steps": n,
            "max_target_error_mm": 1000.0 * err_p, "max_target_error_deg": float(np.degrees(err_r)),
            "max_tcp_error_mm": 1000.0 * err_tcp,
            "first_divergence_step": diverged, "norm_max_error": norm_err, "norm_clipped": clipped,
            "gripper_changes": changes}


INTERFACES = ("old", "new")


def expert_through_interface(env, seed: int, interface: str = "new", error: np.ndarray | None = None,
                             cfg: ActionSpaceConfig | None = None, expert_sees_target: bool = False,
                             options: dict | None = None) -> dict:
    """One closed-loop expert episode whose every command goes through an action interface, with an error added.

    ``"old"``: the expert's delta action + error, applied by the env to its hidden controller target (the error
    accumulates there). ``"new"``: the expert's next target as a policy predicts it (``policy_targets`` in
    ``cfg.frame``: by default absolute in the base frame, rotation from DOWN) + error, turned into the env action by
    ``env_action`` from the controller target read at that step, the gripper bit through ``GripperSnap`` (the error
    does not accumulate). The expert re-reads the
    scene every step but plans against the target it believes it set (its own commands, without the error): a
    policy never observes the controller target, so it cannot see or undo an error there. With
    ``expert_sees_target`` it plans against the real target instead, and so undoes each error itself.

    Args:
        env: a tacsim env (``tasks.make``; its time limit ends the episode).
        seed, options: the reset.
        interface: ``"old"`` or ``"new"``.
        error: (T, 7) added at step t, in the interface's own units (env action units for old, metres / radians /
            bit for new); T at least the episode's time limit. None: no error.
        cfg: action scaling and gripper thresholds (default: the robot's controller).
        expert_sees_target: see above.

    Returns:
        {"success", "steps", "median_gel_force_n" (``tactile_normal_force_n`` over the steps with the gel in contact),
        "median_part_force_n", "max_part_force_n" (``ft_force_n``, the part or tool on the world, over the steps
        above 0.5 N), "final_drift_mm", "final_drift_deg" (|target - TCP| at the end), "final_hidden_error_mm",
        "max_hidden_error_mm" (|real target - the target the expert believes|), "seconds"}; None where no step
        qualified.
    """
    if interface not in INTERFACES:
        raise ValueError(f"interface must be one of {INTERFACES}, got {interface!r}")
    robot = env.unwrapped.robot
    cfg = cfg or ActionSpaceConfig.for_controller(robot.config)
    obs, info = env.reset(seed=seed, options=options)
    expert = env.unwrapped.expert()
    believed = robot.target
    snap = GripperSnap(cfg)
    gel, part, hidden = [], [], []
    t, done, t0 = 0, False, time.perf_counter()
    while not done:
        tcp = pose_vector(robot.tcp_pose())
        real = robot.target
        if not expert_sees_target:
            robot.target = believed
        a = np.asarray(expert.act(obs, info), np.float64)
        robot.apply_action(a)  # the env's own update and clamp: the target the expert means to set
        planned = robot.target
        robot.target = real
        believed = planned
        e = 0.0 if error is None else error[t]
        if interface == "old":
            action = np.clip(a + e, -1.0, 1.0)
        else:
            label = policy_targets(tcp, pose_vector(planned), a[6], cfg.frame) + e
            action = env_action(target_pose(tcp, label, cfg.frame), pose_vector(real), snap(label[-1]), cfg)
        obs, _, terminated, truncated, info = env.step(action.astype(np.float32))
        if info.get("gel_contact") or info["tactile_in_contact"]:
            gel.append(info["tactile_normal_force_n"])
        if info.get("ft_force_n", 0.0) > 0.5:
            part.append(info["ft_force_n"])
        hidden.append(float(np.linalg.norm(robot.target.p - believed.p)))
        t += 1
        done = terminated or truncated
    drift = preload(pose_vector(robot.tcp_pose()), pose_vector(robot.target))

    def rounded(v, f=np.median):
        return round(float(f(v)), 2) if v else None

    return {"success": bool(info["success"]), "steps": t, "median_gel_force_n": rounded(gel),
            "median_part_force_n": rounded(part), "max_part_force_n": rounded(part, np.max),
            "final_drift_mm": round(1000 * float(np.linalg.norm(drift[:3])), 2),
            "final_drift_deg": round(float(np.degrees(np.linalg.norm(drift[3:]))), 2),
            "final_hidden_error_mm": round(1000 * hidden[-1], 2), "max_hidden_error_mm": round(1000 * max(hidden), 2),
            "seconds": round(time.perf_counter() - t0, 1)}


# -- the closed-loop oracle policy -----------------------------------------------------------------------
def label_stats(recordings) -> tuple[np.ndarray, np.ndarray]:
    """Per-task q01 / q99 of the 7-d frame labels (frame "base") of recorded expert episodes, as a trainer computes
    them over its corpus: ``frame_labels`` of each recording's ``controller_target`` and ``action``."""
    return A.quantile_stats(np.concatenate([A.frame_labels(r.controller_target, r.action) for r in recordings]))


def float32_round_trip(labels: np.ndarray, stats: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Labels through the model's normalisation and back as its float32 tensors carry them.

    The policy model keeps q01 / q99 in float32 buffers and predicts float32 normalised chunks
    (policy.family.model.PolicyModel); this is ``normalize``, a float32 cast, ``unnormalize`` with the float32 stats
    (the arithmetic in float64 on float32 inputs: within an ulp of float32 of the model's).

    Returns:
        (de-normalised labels (..., 7) float64, normalised labels (..., 7) float32).
    """
    lo, hi = (np.asarray(x, np.float32) for x in stats)
    z = A.normalize(np.asarray(labels, np.float32), lo, hi).astype(np.float32)
    return A.unnormalize(z, lo, hi).astype(np.float32).astype(np.float64), z


def _reset_options(task) -> dict:
    """The reset options that reproduce a task's perturbation draw (``tasks.perturbations.Requested``)."""
    r, values = task.requested, {}
    if r.grasp is not None:
        values["grasp"] = {"offset_mm": [r.grasp[0], r.grasp[1]], "rotation_deg": r.grasp[2]}
    if r.target is not None:
        values["target"] = {"displacement_mm": [r.target[0], r.target[1]], "time_fraction": r.target[2]}
    if r.height_mm is not None:
        values["height"] = {"delta_mm": r.height_mm}
    return {"randomization": values}


def physics_state(env) -> np.ndarray:
    """Everything an env's next step depends on that can drift, as one float64 vector: every body's base pose and
    velocity, the robot's joint positions and velocities, the controller target and gripper command. Two envs that
    agree on it bit for bit (and on the step count) step alike; ``OraclePolicy`` checks its shadow with it."""
    base = env.unwrapped
    pb, robot = base.world.pb, base.robot
    parts = []
    for body in base.world.bodies.values():
        p, q = pb.getBasePositionAndOrientation(body.uid)
        v, w = pb.getBaseVelocity(body.uid)
        parts += [p, q, v, w]
    for s in pb.getJointStates(robot.uid, range(pb.getNumJoints(robot.uid))):
        parts.append(s[:2])
    parts += [pose_vector(robot.target), [robot.gripper_cmd, base.task.step_count]]
    return np.concatenate([np.asarray(x, np.float64).ravel() for x in parts])


class ShadowDivergedError(RuntimeError):
    """The oracle's shadow env is not where the evaluated episode is (the replay of its actions is not exact)."""


class OraclePolicy:
    """The scripted expert's own labels through the policy data path, as a policy the evaluator runs (issue 30).

    At each query it answers with what a perfectly trained policy would predict from the current state: the expert's
    next ``horizon`` frame labels (``frame_labels``: the controller target after each action, frame "base", and the
    gripper bit), found by lookahead in a shadow env, then sent through the path a trained policy's output takes:
    normalised with the task's q01 / q99 stats and back as float32 tensors (``float32_round_trip``),
    ``from_policy_pose``, the gripper bit through ``GripperSnap`` over the entries executed, returned as
    ``PolicyOutput(targets=...)``. The evaluator (policy.eval.runner.run_episode) turns each entry into the env action
    from the controller target it observes at that step. A success rate below the expert's on the same draws points
    at a bug in that path.

    The shadow is a second env of the same task, config and task options (cameras off: they only read the world),
    reset with the evaluated episode's seed and perturbation draw. At a query at step t it is reset and every env
    action the episode executed is applied in order (exact: the simulation is deterministic, and ``physics_state``
    is compared bit for bit with the evaluated env before each lookahead; a mismatch raises
    ``ShadowDivergedError``), while a shadow expert (``env.expert()``, seeded by the env) is shown every shadow step
    (``act(obs, info)``) so its state machine is where the episode's would be; then the shadow steps ``horizon`` times
    with that expert's own actions and records the controller targets (``observation.controller_target``, float32 as a
    dataset records them) and gripper commands. A step past the shadow's termination repeats its last label (as
    training chunks repeat an episode's last frame). The cost is O(T^2 / execute) shadow steps an episode
    (``shadow_steps`` in each chunk's info); an exact state copy (PyBullet saveState plus the env's and the expert's
    Python state) would make it O(T) but is not proven exact here.

    The executed actions are read at the env: ``attach`` wraps this env instance's ``step`` to log each action before
    the env applies it (``reset`` and ``close`` unwrap it), so the shadow replays what the evaluator sent, not what
    this policy meant to send. Suites with scene randomisation (``SceneRandomizer``: masses, frictions) are not
    reproduced by a reset; their episodes raise ``ShadowDivergedError`` as soon as the physics differs.

    Args:
        stats: task id -> (q01, q99) of the 7-d labels (``label_stats`` of a few recorded expert episodes); a task
            without an entry gets stats from ``stats_draws`` expert episodes recorded in the shadow env at attach
            (env seeds ``stats_seed`` onwards, no perturbation). The stats must span the evaluated draws, as a
            trainer's corpus spans its evaluation: a label more than half the q01..q99 range outside it is clipped
            (``NORM_CLIP``), i.e. a target the path cannot ask for (2 PegInHole draws span 17 mm of x, and the 25-step
            draw of the test fails with them).
        horizon, n_action_steps: H labels a chunk holds, entries executed per query by default.
        tactile_scale: the env's tactile image size (``ObsRequirements.tactile_scale``; the touch image is not read,
            but the gel's contact model is part of the physics).
        action_space: gripper thresholds (default ``ActionSpaceConfig()``; the frame must be "base").
        stats_draws, stats_seed: see ``stats``.
    """

    name = "oracle"
    image_history = 0
    training_draws = frozenset()
    needs_env = True

    def __init__(self, stats: dict | None = None, horizon: int = 16, n_action_steps: int = 8,
                 tactile_scale: float = 0.25, action_space: ActionSpaceConfig | None = None, stats_draws: int = 5,
                 stats_seed: int = 900_000):
        if not 1 <= int(n_action_steps) <= int(horizon):
            raise ValueError(f"OraclePolicy needs 1 <= n_action_steps <= horizon, got {n_action_steps} and {horizon}")
        self.cfg = action_space or ActionSpaceConfig()
        if self.cfg.frame != "base":
            raise ValueError("OraclePolicy predicts frame 'base' targets (what the evaluator reads); got "
                             f"{self.cfg.frame!r}")
        self.stats = {k: (np.asarray(lo, np.float64), np.asarray(hi, np.float64))
                      for k, (lo, hi) in (stats or {}).items()}
        self.horizon, self.n_action_steps = int(horizon), int(n_action_steps)
        self.requirements = ObsRequirements(views=(), tactile=False, tactile_scale=float(tactile_scale))
        self.stats_draws, self.stats_seed = int(stats_draws), int(stats_seed)
        self.info: dict = {}  # set by the evaluator before each call (needs_env); the shadow has its own
        self._shadow = None   # (key, env)
        self._env = None
        self._executed: list[np.ndarray] = []
        self._snap = GripperSnap(self.cfg)
        self._pending_bits = np.zeros(0)  # the last chunk's de-normalised bits, not yet fed to the snap
        self._queried_at = 0
        self.shadow_steps = 0   # this episode's, for the cost
        self.shadow_seconds = 0.0

    # -- policy.interface.Policy ----------------------------------------------------------------------
    def reset(self, seed: int) -> None:
        self._unwrap()
        self._executed, self._pending_bits, self._queried_at = [], np.zeros(0), 0
        self._snap.reset()
        self.shadow_steps, self.shadow_seconds = 0, 0.0

    def attach(self, env) -> None:
        """Bind to the evaluated env's current episode (after its reset): build or reuse the shadow, read the
        episode's seed and perturbation draw, log the actions the env executes from now on."""
        base = env.unwrapped
        self._unwrap()
        if base.np_random_seed is None or base.np_random_seed < 0:
            raise ValueError("OraclePolicy needs an env reset with an explicit seed (env.reset(seed=...))")
        self._seed, self._options = int(base.np_random_seed), _reset_options(base.task)
        self._shadow_env(base)
        if base.env_id not in self.stats:
            recs = [record_expert(self._shadow[1], self.stats_seed + i) for i in range(self.stats_draws)]
            self.stats[base.env_id] = label_stats(recs)
        self._executed = []
        log, step = self._executed, type(base).step

        def logged_step(action):
            log.append(np.array(action, copy=True))
            return step(base, action)

        base.step = logged_step  # an instance attribute: the class's step is untouched
        self._env = base

    def observe(self, obs: dict) -> None:
        pass  # the shadow reads the state itself

    def act(self, obs: dict) -> PolicyOutput:
        if self._env is None:
            raise RuntimeError("OraclePolicy.act before attach(env): the evaluator binds it after reset")
        t0 = time.perf_counter()
        t = len(self._executed)
        # The snap's state is the one after the entries of the last chunk that were executed.
        for p in self._pending_bits[:t - self._queried_at]:
            self._snap(p)
        labels, n = self._lookahead(t)
        lo, hi = self.stats[self._env.env_id]
        back, z = float32_round_trip(labels, (lo, hi))
        snap = copy.deepcopy(self._snap)
        bits = np.array([snap(p) for p in back[:, -1]], np.float64)
        self._pending_bits, self._queried_at = back[:, -1].copy(), t
        targets = np.concatenate([A.from_policy_pose(back[:, :-1]), bits[:, None]], axis=1)
        k = self.n_action_steps
        d = A.relative_pose(A.from_policy_pose(labels[:k, :-1]), targets[:k, :6])
        self.shadow_steps += n
        self.shadow_seconds += time.perf_counter() - t0
        info = {"shadow_steps": n, "clipped": int(np.sum(np.abs(z[:k]) >= NORM_CLIP)),
                "round_trip_um": round(1e6 * float(np.max(np.linalg.norm(d[:, :3], axis=1))), 4),
                "round_trip_urad": round(1e6 * float(np.max(np.linalg.norm(d[:, 3:], axis=1))), 4)}
        return PolicyOutput(targets=targets, info=info)

    def close(self) -> None:
        """Close the shadow env and unwrap the evaluated env's step."""
        self._unwrap()
        if self._shadow is not None:
            self._shadow[1].close()
            self._shadow = None

    # -- the shadow -----------------------------------------------------------------------------------
    def _unwrap(self) -> None:
        if self._env is not None:
            vars(self._env).pop("step", None)
            self._env = None

    def _shadow_env(self, base):
        from tasks.env import TacsimEnv
        kw = {}
        if base.task.placement_scale != 1.0:
            kw["placement_scale"] = base.task.placement_scale
        if getattr(base.task, "clearance_levels", False):
            kw["clearance_levels"] = True
        config = replace(base.config, cameras=False)
        key = json.dumps([base.env_id, config.to_dict(), kw], sort_keys=True)
        if self._shadow is None or self._shadow[0] != key:
            if self._shadow is not None:
                self._shadow[1].close()
            # The episode env's own sensor object: the same sensor, its YAML not read again.
            self._shadow = (key, TacsimEnv(base.env_id, config, sensor_config=base.nominal_sensor_config, **kw))
        return self._shadow[1]

    def _lookahead(self, t: int) -> tuple[np.ndarray, int]:
        """The expert's next ``horizon`` frame labels from the episode's state after its first t actions, and the
        shadow steps it took."""
        env = self._shadow[1]
        obs, info = env.reset(seed=self._seed, options=self._options)
        expert = env.expert()
        for i, a in enumerate(self._executed[:t]):
            expert.act(obs, info)  # advances its state machine; the episode's own action is applied
            obs, _, terminated, _, info = env.step(a)
            if terminated and i < t - 1:
                raise ShadowDivergedError(f"{env.env_id}: the shadow's replay ended at step {i + 1} of {t}, the "
                                          "evaluated episode did not")
        mine, theirs = physics_state(env), physics_state(self._env)
        if not np.array_equal(mine, theirs):
            bad = int(np.flatnonzero(mine != theirs)[0])
            raise ShadowDivergedError(
                f"{env.env_id}: the shadow env replaying the episode's {t} actions is not where the episode is "
                f"(physics_state entry {bad}: {mine[bad]!r} vs {theirs[bad]!r}); the oracle needs a reset that "
                "reproduces the episode (no scene randomisation) and every executed action")
        targets, actions, done, stepped = [obs[CONTROLLER_TARGET]], [], False, 0
        for _ in range(self.horizon):
            if done:  # past the end: the last frame repeated, as training chunks are padded
                targets.append(targets[-1])
                actions.append(actions[-1])
                continue
            a = np.asarray(expert.act(obs, info), np.float32)
            obs, _, terminated, _, info = env.step(a)
            targets.append(obs[CONTROLLER_TARGET])
            actions.append(a)
            done, stepped = bool(terminated), stepped + 1
        labels = A.frame_labels(np.array(targets), np.array(actions + [actions[-1]]))[:self.horizon]
        return labels, t + stepped
