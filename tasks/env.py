"""Gymnasium wrapper: one World + robot + task per env, LeRobot observation keys, numpy throughout."""

from __future__ import annotations

import string
from collections import deque
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from tasks import catalog  # noqa: F401  (registers the ids `make` resolves)
from tasks.base import PHASES, TASKS, resolve_task, run_control_step
from tacsim.view_cameras import CAMERA_VIEWS, DEFAULT_CAMERA_SIZE, check_camera_size
from tasks.outcome import HOLD_STEPS
from tacsim.gelsight.config import scaled_sensor_config
# The observation keys' home is tacsim.obs_keys (readers of corpora need them without the tasks); named here too.
from tacsim.obs_keys import CONTROLLER_TARGET, IMAGE_KEYS, INSTRUCTION, STATE, TACTILE_IMAGE, TACTILE_MARKERS  # noqa: F401


@dataclass(frozen=True)
class EnvConfig:
    """Env settings (JSON-serialisable; units in names).

    Attributes:
        camera_height, camera_width: RGB size of the base, side and wrist cameras (pixels; default
            tacsim.view_cameras.DEFAULT_CAMERA_SIZE, every command's default too; range checked there).
        cameras: render the RGB cameras (off: the image keys hold zeros).
        camera_views: which of base, side, wrist are rendered when cameras is on (the others hold
            zeros): a CMP corpus that keeps only the wrist view need not pay for the other two.
        tactile: run the GelSight sensor (needs SAPIEN; it renders depth only in contact).
            Off: the tactile keys hold the no-contact values.
        tactile_scale: GelSight image size relative to the native 240 x 320 (same field of view).
        control_hz, physics_hz: control rate and physics rate (a whole multiple of it).
        wrist_fovy_deg: vertical field of view of the wrist camera.
        max_tcp_speed_m_per_s: a guard: a tcp faster than this ends the episode as unstable.
        sensor: a sensor YAML (tacsim.gelsight.config), None for the shipped GelSight Mini. A caller
            that has already resolved the run's sensor passes the object to the env instead
            (``TacsimEnv(..., sensor_config=...)``); this path is then the record of where it came from.
    """

    camera_height: int = DEFAULT_CAMERA_SIZE
    camera_width: int = DEFAULT_CAMERA_SIZE
    cameras: bool = True
    camera_views: tuple = CAMERA_VIEWS
    tactile: bool = True
    tactile_scale: float = 1.0
    control_hz: float = 20.0
    physics_hz: float = 480.0
    wrist_fovy_deg: float = 60.0
    max_tcp_speed_m_per_s: float = 3.0
    sensor: str | None = None

    def __post_init__(self) -> None:
        for k in ("camera_height", "camera_width"):
            check_camera_size(getattr(self, k), f"EnvConfig.{k}")
        if not 0.05 <= self.tactile_scale <= 1.0:
            raise ValueError(f"EnvConfig.tactile_scale must be in [0.05, 1], got {self.tactile_scale!r}")
        if not 1 <= self.control_hz <= 100:
            raise ValueError(f"EnvConfig.control_hz must be in [1, 100] Hz, got {self.control_hz!r}")
        object.__setattr__(self, "camera_views", tuple(self.camera_views))
        bad = [v for v in self.camera_views if v not in CAMERA_VIEWS]
        if bad:
            raise ValueError(f"EnvConfig.camera_views: unknown view(s) {bad}; use base, side, wrist")

    @classmethod
    def square(cls, camera_size: int = DEFAULT_CAMERA_SIZE, views: tuple | None = None, *, cameras: bool | None = None,
               tactile: bool = True, tactile_scale: float = 1.0, sensor: str | None = None) -> "EnvConfig":
        """An episode env's config as every command builds it (randomization.episode_env.env_spec): square
        cameras of `camera_size` for `views` (None: all three), rendered when `cameras` (None: when any view is
        named; with none, the views stay all three and hold zeros), touch as given.

        Raises:
            ValueError: a size, scale or view this config refuses.
        """
        views = CAMERA_VIEWS if views is None else tuple(views)
        return cls(camera_height=camera_size, camera_width=camera_size,
                   cameras=bool(views) if cameras is None else cameras, camera_views=views or CAMERA_VIEWS,
                   tactile=tactile, tactile_scale=tactile_scale, sensor=sensor)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "EnvConfig":
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ValueError(f"unknown EnvConfig field(s) {bad}; known: {sorted(known)}")
        return cls(**d)


def sensor_config_for(scale: float, sensor=None):
    """The sensor config an env with EnvConfig(tactile_scale=scale, sensor=sensor) runs: the sensor
    (a SensorConfig, a YAML path, or None for the shipped one: tacsim.gelsight.config.resolve_sensor_config),
    its image scaled with the same field of view."""
    from tacsim.gelsight.config import resolve_sensor_config
    return scaled_sensor_config(resolve_sensor_config(sensor), scale)


def env_sensor_config(config: EnvConfig, sensor_config=None):
    """The nominal (unscaled) sensor an env built as TacsimEnv(task, config, sensor_config=...) runs:
    `sensor_config` when given (a caller that resolved the run's sensor), else config.sensor resolved
    (tacsim.gelsight.config.resolve_sensor_config: the shipped YAML when None)."""
    from tacsim.gelsight.config import resolve_sensor_config
    return resolve_sensor_config(config.sensor if sensor_config is None else sensor_config)


class TacsimEnv(gymnasium.Env):
    """A registered task as a ``gymnasium.Env``.

    Args:
        task: a registered id (``tacsim/PegInHole-v0``) or short name.
        config: an ``EnvConfig`` or its dict.
        render_mode: None or ``"rgb_array"`` (the three cameras side by side).
        sensor_config: the run's nominal (unscaled) sensor, already resolved; None: resolved here from
            ``config.sensor`` (``resolve_sensor_config``: the shipped YAML when that is None). Kept as
            ``nominal_sensor_config``; ``sensor_config`` is it at ``config.tactile_scale``.
        **task_kwargs: options of the task class.

    Observation (a Dict): the three camera images (H, W, 3 uint8), the tactile image (uint8), the
    marker positions (N, 2 float32, pixels), the 7-d state (tcp xyz m, rotation vector rad, gripper
    opening m) and the instruction (``task``, Text). Action: 7-d in [-1, 1] (delta xyz, delta
    rotation vector, gripper: -1 closed .. 1 open); see ``tacsim.robot.PandaGelSight.apply_action``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, task: str, config: EnvConfig | dict | None = None, render_mode: str | None = None, *,
                 sensor_config=None, **task_kwargs: Any):
        import assets
        from tacsim.robot import ControllerConfig, PandaGelSight
        from tacsim.world import World, WorldConfig
        self.env_id = resolve_task(task)
        # The task first: its options are checked before a PyBullet world exists to be left open.
        self.task = TASKS[self.env_id](**task_kwargs)
        if isinstance(config, dict):
            config = EnvConfig.from_dict(config)
        self.config = cfg = config or EnvConfig()
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=cfg.control_hz)
        # The sensor before the world, like the task: a bad sensor YAML leaves no world open.
        self.nominal_sensor_config = env_sensor_config(cfg, sensor_config)
        sc = scaled_sensor_config(self.nominal_sensor_config, cfg.tactile_scale)
        self.sensor_config = sc if cfg.tactile else None
        render = cfg.cameras or cfg.tactile or render_mode is not None
        self.world = World(WorldConfig(physics_hz=cfg.physics_hz, control_hz=cfg.control_hz, render=render))
        self.world.add_primitive("table", "box", (0.7, 0.6, 0.02), pose=_pose([0.45, 0.0, -0.02]),
                                 rgba=(0.55, 0.45, 0.35, 1.0))
        fingertip = assets.build_asset("gelsight_fingertip")
        self.robot = PandaGelSight(self.world, fingertip, assets.cache_root() / "robot", ControllerConfig(),
                                   sensor_config=self.sensor_config)
        self.task.world, self.task.robot = self.world, self.robot
        if getattr(self.task, "grip_force_n", None) is not None:
            self.robot.config = replace(self.robot.config, grip_force_n=float(self.task.grip_force_n))
        self.task.load_scene(self.world, self.robot)
        self.cameras = {}
        if cfg.cameras or render_mode is not None:
            self._add_cameras()
        from tacsim.gelsight.constants import build_constants
        from tacsim.gelsight.optics_numpy import reference_frame
        self._reference = reference_frame(build_constants(sc), 0)
        th, tw = self._reference.image.shape[:2]
        n_markers = len(self._reference.markers_initial)
        h, w = cfg.camera_height, cfg.camera_width
        img = spaces.Box(0, 255, (h, w, 3), np.uint8)
        self.observation_space = spaces.Dict({
            **{k: img for k in IMAGE_KEYS},
            TACTILE_IMAGE: spaces.Box(0, 255, (th, tw, 3), np.uint8),
            TACTILE_MARKERS: spaces.Box(-1e4, 1e4, (n_markers, 2), np.float32),
            STATE: spaces.Box(-1e3, 1e3, (7,), np.float32),
            CONTROLLER_TARGET: spaces.Box(-1e3, 1e3, (6,), np.float32),
            INSTRUCTION: spaces.Text(max_length=256, charset=string.printable),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        self._cameras_next = True  # whether the next step's observation renders the RGB cameras
        self._gel_history: deque[bool] = deque(maxlen=HOLD_STEPS)  # gel contact, last HOLD_STEPS steps

    # -- cameras -------------------------------------------------------------------------------
    def _add_cameras(self) -> None:
        from tacsim.camera import CameraConfig, look_at
        from tacsim.transforms import Pose
        cfg = self.config
        for name, (eye, target) in self.task.camera_targets().items():
            self.cameras[name] = self.world.add_camera(
                CameraConfig(name=name, width=cfg.camera_width, height=cfg.camera_height, fovy_deg=45.0),
                pose=look_at(eye, target))
        # Wrist: on the hand, behind and above the jaw, looking down the fingers past the object.
        hand_T_cam = look_at((0.075, -0.012, 0.02), (0.0, -0.012, 0.17), up=(-1.0, 0.0, 0.0))
        self.cameras["wrist"] = self.world.add_camera(
            CameraConfig(name="wrist", width=cfg.camera_width, height=cfg.camera_height,
                         fovy_deg=cfg.wrist_fovy_deg, near=0.01),
            mount=(self.robot.body, self.robot.hand_link, hand_T_cam))
        _ = Pose

    def render_cameras_next(self, render: bool) -> None:
        """Whether the next `step`'s observation renders the RGB cameras (default: yes; `reset` always
        does). Off, its images are zeros, as for a view the env does not render. The cameras only read
        the world, so the physics, the touch and the rest of the observation do not change; the
        closed-loop evaluator turns them off on the steps inside a chunk whose images the policy never
        reads, where the three pictures are most of a step's time on a CPU renderer (docs/evaluation.md)."""
        self._cameras_next = bool(render)

    def _images(self, render: bool = True) -> dict[str, np.ndarray]:
        cfg = self.config
        out = {}
        render = render and bool(self.cameras)
        if render:  # the poses were mirrored by _observe, the only caller
            self.world.update_render()
        for key in IMAGE_KEYS:
            view = key.rsplit(".", 1)[-1]
            cam = self.cameras.get(view)
            if not render or cam is None or not cfg.cameras or view not in cfg.camera_views:
                out[key] = np.zeros((cfg.camera_height, cfg.camera_width, 3), np.uint8)
            else:
                cam.take_picture()
                out[key] = cam.rgb()
        return out

    # -- gymnasium -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.task.step_count = 0
        self.task.ever_aligned = False
        self.world.control_steps = 0
        if self.robot.sensor is not None:
            # The gel's PyBullet stiffness follows the touch model (docs/sensor.md "Gel mechanics");
            # an episode starts from the config's, not from where the last one left it.
            self.robot.sensor.reset_compliance()
        self._flush_contacts()
        self.task.begin_episode(options or {})
        self.task.initialize_episode(self.np_random, options or {})
        self.task.apply_reset_perturbations()
        sensor_seed, self._expert_seed = (int(x) for x in self.np_random.integers(2**31, size=2))
        if self.robot.sensor is not None:
            # Per-episode sensor state: no shear anchor, noise choice seeded by the episode.
            self.robot.sensor._anchor = None
            self.robot.sensor._rng = np.random.default_rng(sensor_seed)
        self._cameras_next = True
        self._gel_history.clear()
        obs, info = self._observe(unstable=False)
        return obs, info

    def _flush_contacts(self) -> None:
        """Forget PyBullet's contact caches (persistent manifolds, warm-start impulses) so an episode
        does not depend on the one before: move every body apart, let the broadphase drop all pairs,
        move them back."""
        c = self.world.pb
        saved = []
        for i, body in enumerate(self.world.bodies.values()):
            p, q = c.getBasePositionAndOrientation(body.uid)
            saved.append((body.uid, p, q))
            c.resetBasePositionAndOrientation(body.uid, [100.0 + 10.0 * i, 0.0, 0.0], q)
        c.performCollisionDetection()
        for uid, p, q in saved:
            c.resetBasePositionAndOrientation(uid, p, q)
            c.resetBaseVelocity(uid, [0, 0, 0], [0, 0, 0])

    def step(self, action):
        a = np.asarray(action, np.float64).reshape(7)
        self.robot.apply_action(a)
        run_control_step(self.task)
        self.task.step_count += 1
        self.task.after_env_step()
        v, _ = self.robot.tcp_velocity()
        state = self.robot.state()
        unstable = bool(not np.all(np.isfinite(state)) or np.linalg.norm(v) > self.config.max_tcp_speed_m_per_s)
        obs, info = self._observe(unstable, cameras=self._cameras_next)
        self._cameras_next = True
        reward = 1.0 if info["success"] else 0.0
        # A task finished by a dropped part ends the episode as a failure: nothing the robot does next
        # can make it the robot's success.
        terminated = bool(info["success"] or unstable or info["dropped_part"])
        return obs, reward, terminated, False, info

    def _observe(self, unstable: bool, cameras: bool = True):
        self.world.sync_render()
        ev = self.task.evaluate()
        self.task.ever_aligned = self.task.ever_aligned or bool(ev["aligned"])
        if ev["phase"] not in PHASES:
            raise RuntimeError(f"{self.env_id}: evaluate() returned unknown phase {ev['phase']!r}")
        held = self.task.held_body
        gel_contact = self.robot.gel_touching(None if held is None else held.uid)
        self._gel_history.append(gel_contact)
        success, dropped = bool(ev["success"]), False
        if success and not self.task.releases_part and not any(self._gel_history):
            # Completed with the hand off the part for HOLD_STEPS steps: gravity did it (tasks/outcome.py).
            success, dropped = False, True
            ev = dict(ev, phase="interaction" if ev["aligned"] else "alignment")
        frame = self.robot.sensor.read() if self.robot.sensor is not None else self._reference
        state = np.nan_to_num(self.robot.state(), nan=0.0, posinf=1e3, neginf=-1e3).clip(-1e3, 1e3)
        target = self.robot.target
        obs = {**self._images(cameras),
               # Copies: without touch the frame is the cached reference, and observations must
               # not share arrays between calls (users keep them).
               TACTILE_IMAGE: np.array(frame.image, np.uint8, copy=True, order="C"),
               TACTILE_MARKERS: np.array(frame.markers_current, np.float32, copy=True).reshape(-1, 2),
               STATE: state.astype(np.float32),
               CONTROLLER_TARGET: np.concatenate([target.p, target.rotation.as_rotvec()]).astype(np.float32),
               INSTRUCTION: self.task.instruction}
        info = {
            "phase": ev["phase"], "phase_index": PHASES.index(ev["phase"]),
            "aligned": bool(ev["aligned"]), "success": success, "dropped_part": dropped,
            "gel_contact": gel_contact, "ever_aligned": bool(self.task.ever_aligned),
            "tactile_normal_force_n": float(frame.normal_force_n),
            "tactile_shear_mm": tuple(float(x) for x in frame.shear_mm),
            "tactile_in_contact": bool(np.any(frame.contact_mask)),
            "unstable": unstable, "instruction": self.task.instruction,
            **{k: v for k, v in ev.items() if k not in ("phase", "aligned", "success")},
            **self.task.contact_readings(),
        }
        return obs, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if not self.cameras:
            raise RuntimeError("rendering needs the cameras: EnvConfig(cameras=True)")
        self.world.sync_render()
        self.world.update_render()
        imgs = []
        for name in CAMERA_VIEWS:
            cam = self.cameras[name]
            cam.take_picture()
            imgs.append(cam.rgb())
        return np.concatenate(imgs, axis=1)

    @property
    def touch_record(self):
        """What the GelSight's optics and markers were given for the last observation (a
        tacsim.gelsight.record.TouchRecord), or None without the sensor (EnvConfig.tactile off)."""
        return None if self.robot.sensor is None else self.robot.sensor.last_record

    def expert(self):
        """A scripted expert for the current episode (call after reset)."""
        return self.task.make_expert(np.random.default_rng(self._expert_seed))

    def close(self) -> None:
        if getattr(self, "world", None) is not None:
            self.world.close()
            self.world = None


def _pose(p):
    from tacsim.transforms import Pose
    return Pose(p)


def make(task: str, config: EnvConfig | dict | None = None, **kw) -> gymnasium.Env:
    """``gymnasium.make`` for a tacsim task (id or short name)."""
    return gymnasium.make(resolve_task(task), config=config, **kw)

