"""Run episodes of a task (scripted expert or random actions), summarise, optionally record an MP4."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from tacsim.view_cameras import CAMERA_VIEWS, DEFAULT_CAMERA_SIZE, check_camera_size
from tasks.base import TWO_PHASE


@dataclass(frozen=True)
class RolloutConfig:
    """What `tacsim rollout` runs (JSON-serialisable)."""

    task: str
    episodes: int = 1
    seed: int = 0
    expert: bool = True
    video: str | None = None
    camera_size: int = DEFAULT_CAMERA_SIZE  # the factory's default too, so a rollout shows what a dataset holds
    tactile_scale: float = 1.0
    cameras: bool | None = None   # None: on only when recording a video
    max_steps: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.episodes, int) or self.episodes < 1:
            raise ValueError(f"--episodes must be a positive integer, got {self.episodes!r}")
        if self.video is not None:
            from assets.outputs import check_out_file
            # Before any episode runs: a file of the user's is never replaced (one rollout wrote may be).
            check_out_file(self.video, (".mp4",), flag="--video")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"--max-steps must be positive, got {self.max_steps!r}")
        from tacsim.video import MIN_LOSSY_SIDE_PX
        # The env renders at this size; a video of smaller frames is not reproducible (see tacsim.video), so a
        # rollout, whose video is lossy, takes no less with or without --video (generate's lossless cameras may).
        check_camera_size(self.camera_size, "--camera-size", floor=MIN_LOSSY_SIDE_PX)

    @property
    def renders_cameras(self) -> bool:
        """Whether the env renders its RGB cameras: `cameras`, or when that is None, whether a video is made."""
        return self.video is not None if self.cameras is None else self.cameras


@dataclass
class EpisodeResult:
    seed: int
    success: bool
    aligned: bool
    steps: int
    final_phase: str
    unstable: bool
    seconds: float
    phases: list = field(default_factory=list, repr=False)
    detail: dict = field(default_factory=dict, repr=False)


def run_rollouts(cfg: RolloutConfig, progress=None, prepare=None, task_kwargs: dict | None = None,
                 env_config=None) -> dict:
    """Run ``cfg.episodes`` episodes with seeds ``seed, seed + 1, ...``.

    Args:
        progress: called with each finished episode's EpisodeResult.
        prepare: optional ``prepare(env, episode) -> (seed, reset_options, detail)`` called before each
            reset (on the unwrapped env): how `tacsim rollout --perturb/--dr/--spec` applies the data
            factory's per-episode draw (the randomization package lies above tasks, so it comes in from
            the CLI). ``detail`` (a dict) is added to the episode's row.
        task_kwargs: options of the task class (e.g. ``clearance_levels=True`` to randomize clearance).
        env_config: the env's tasks.env.EnvConfig (`tacsim rollout` passes the episode seam's,
            randomization.episode_env.env_spec, with its task_kwargs); None: ``EnvConfig.square`` of cfg's
            camera size, cameras and tactile scale, the same config.

    Returns:
        A summary dict: task, episodes, success_rate, alignment_rate (two-phase tasks), mean steps,
        control steps per second, per-episode rows.
    """
    import gymnasium

    import tasks
    from tasks.base import MAX_STEPS, resolve_task
    from tasks.step_facts import StepFacts
    env_id = resolve_task(cfg.task)
    if env_config is None:
        env_config = tasks.EnvConfig.square(cfg.camera_size, cameras=cfg.renders_cameras, tactile_scale=cfg.tactile_scale)
    cameras = env_config.cameras
    env = gymnasium.make(env_id, config=env_config, **(task_kwargs or {}))
    max_steps = cfg.max_steps or MAX_STEPS[env_id]
    writer = _VideoWriter(cfg.video, fps=env.unwrapped.config.control_hz) if cfg.video else None
    results: list[EpisodeResult] = []
    total_steps, t_all = 0, time.perf_counter()
    try:
        for ep in range(cfg.episodes):
            t0 = time.perf_counter()
            seed, options, detail = prepare(env.unwrapped, ep) if prepare else (cfg.seed + ep, None, {})
            obs, info = env.reset(seed=seed, options=options)
            if prepare:  # what the task itself applied at reset (perturbations, clearance), as the factory lists it
                detail = {**detail, "applied": [*detail.get("applied", []), *env.unwrapped.task.applied_randomization]}
            expert = env.unwrapped.expert() if cfg.expert else None
            rng = np.random.default_rng(seed)
            facts = StepFacts(info)  # what the factory and the evaluator read from each info too
            steps = 0
            if writer:
                writer.add(obs, info, ep, steps)
            for steps in range(1, max_steps + 1):
                action = expert.act(obs, info) if expert else rng.uniform(-1, 1, 7).astype(np.float32)
                obs, _, terminated, truncated, info = env.step(action)
                facts.add(info)
                if writer:
                    writer.add(obs, info, ep, steps)
                if terminated or truncated:
                    break
            total_steps += steps
            r = EpisodeResult(seed=seed, success=bool(info["success"]), aligned=bool(info["ever_aligned"]),
                              steps=steps, final_phase=info["phase"], unstable=bool(info["unstable"]),
                              seconds=time.perf_counter() - t0, phases=facts.phase, detail=detail)
            results.append(r)
            if progress:
                progress(r)
    finally:
        if writer:
            writer.close()
        env.close()
    n = len(results)
    summary = {
        "task": env_id, "episodes": n, "seed": cfg.seed, "policy": "expert" if cfg.expert else "random",
        "success_rate": sum(r.success for r in results) / n,
        "mean_steps": float(np.mean([r.steps for r in results])),
        "unstable": sum(r.unstable for r in results),
        "steps_per_second": total_steps / max(time.perf_counter() - t_all, 1e-9),
        "cameras": cameras, "video": cfg.video,
    }
    if env_id in TWO_PHASE:
        summary["alignment_rate"] = sum(r.aligned for r in results) / n
        summary["interaction_rate"] = summary["success_rate"]
    summary["episodes_detail"] = [{"seed": r.seed, "success": r.success, "aligned": r.aligned, "steps": r.steps,
                                   "final_phase": r.final_phase, **r.detail} for r in results]
    return summary


class _VideoWriter:
    """Three cameras, the tactile image and an overlay of phase and contact force, one row per frame,
    through tacsim's pinned H.264 writer (the datasets' own), created at the first frame's size."""

    def __init__(self, path: str, fps: float):
        self.path, self.fps = path, fps
        self.writer = None

    def add(self, obs: dict, info: dict, episode: int, step: int) -> None:
        import cv2

        from tacsim.video import VideoWriter
        cams = [obs[f"observation.images.{k}"] for k in CAMERA_VIEWS]
        h = max(256, cams[0].shape[0] * 2)
        cams = [cv2.resize(c, (h * c.shape[1] // c.shape[0], h), interpolation=cv2.INTER_NEAREST) for c in cams]
        tac = obs["observation.tactile.image"]
        tac = cv2.resize(tac, (h * tac.shape[1] // tac.shape[0], h), interpolation=cv2.INTER_AREA)
        frame = np.ascontiguousarray(np.concatenate(cams + [tac], axis=1))
        bar = np.zeros((36, frame.shape[1], 3), np.uint8)
        text = (f"ep {episode} step {step}  phase: {info['phase']}  aligned: {int(info['aligned'])}  "
                f"success: {int(info['success'])}  gel normal force {info['tactile_normal_force_n']:.1f} N  "
                f"part/tool contact {info.get('ft_force_n', 0.0):.1f} N")
        cv2.putText(bar, text, (8, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1, cv2.LINE_AA)
        frame = np.concatenate([bar, frame], axis=0)
        frame = frame[: frame.shape[0] // 2 * 2, : frame.shape[1] // 2 * 2]  # yuv420p: even sides
        if self.writer is None:
            self.writer = VideoWriter(self.path, self.fps, frame.shape[0], frame.shape[1], lossless=False, mark=True)
        self.writer.add(frame)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def format_table(summary: dict) -> str:
    rows = summary["episodes_detail"]
    lines = [f"{'seed':>6} {'success':>8} {'aligned':>8} {'steps':>6}  final phase", "-" * 44]
    for r in rows:
        lines.append(f"{r['seed']:>6} {str(r['success']):>8} {str(r['aligned']):>8} {r['steps']:>6}  {r['final_phase']}")
    lines.append("-" * 44)
    rate = f"success {summary['success_rate']:.0%}"
    if "alignment_rate" in summary:
        rate += f"  alignment {summary['alignment_rate']:.0%}"
    lines.append(f"{summary['task']}: {summary['episodes']} episodes, {rate}, mean {summary['mean_steps']:.1f} steps, "
                 f"{summary['steps_per_second']:.1f} control steps/s")
    return "\n".join(lines)
