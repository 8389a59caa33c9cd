"""Oracle checks of the policy action space (issue 30): the scripted experts driven through it.

``record_expert`` records an expert episode; ``replay_through_interface`` replays a recording open loop through the
policy data path; ``expert_through_interface`` runs the expert closed loop through the old (delta) or the new
(target) interface with an injected error (``bench/bench_policy.py interface``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policy.family.action_space import (EXACT_M, NORM_CLIP, ActionSpaceConfig, GripperSnap, chunk_targets,
                                        env_action, normalize, policy_targets, pose_vector, preload, relative_pose,
                                        target_pose, unnormalize)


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
    """

    seed: int
    options: dict | None
    tcp: np.ndarray
    state: np.ndarray
    target: np.ndarray
    gripper_cmd: np.ndarray
    action: np.ndarray
    success: bool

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
    rows = {k: [] for k in ("tcp", "state", "target", "action")}
    done = False
    while not done:
        rows["tcp"].append(pose_vector(robot.tcp_pose()))
        rows["state"].append(np.asarray(obs["observation.state"], np.float64))
        a = np.asarray(expert.act(obs, info), np.float32)
        obs, _, terminated, truncated, info = env.step(a)
        rows["target"].append(pose_vector(robot.target))
        rows["action"].append(a.astype(np.float64))
        done = terminated or truncated
    arr = {k: np.array(v) for k, v in rows.items()}
    return ExpertRecording(seed=seed, options=options, tcp=arr["tcp"], state=arr["state"], target=arr["target"],
                           gripper_cmd=arr["action"][:, 6].copy(), action=arr["action"], success=bool(info["success"]))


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
        bit = snap(entries[j, 6])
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
    accumulates there). ``"new"``: the expert's next target relative to the observed TCP (``policy_targets``,
    frame ``"tcp"``) + error, turned into the env action by ``env_action`` from the controller target read at
    that step, the gripper bit through ``GripperSnap`` (the error does not accumulate). The expert re-reads the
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
    import time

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
            action = env_action(target_pose(tcp, label, cfg.frame), pose_vector(real), snap(label[6]), cfg)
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
