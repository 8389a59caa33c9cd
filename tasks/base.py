"""Task base class, registry and the helpers every task shares.

A task is one class with a fixed set of hooks, decorated with ``@register_task(id, max_episode_steps)``:

* ``load_scene(world, robot)``: add its bodies once per env (resets move them, never reload);
* ``initialize_episode(rng, options)``: sample the episode (poses, grasp offsets) and place bodies;
* ``substep()``: optional per-physics-step mechanics (screw thread, wiping marks);
* ``evaluate() -> dict``: at least ``aligned``, ``success``, ``phase`` (one of PHASES);
* ``instruction``: the language instruction;
* ``make_expert(rng) -> Expert``: a scripted expert with privileged access to the task.

Perturbations (``tasks.perturbations``): a task names what it can apply in ``perturbations`` and
the bodies of its work surface in ``surface_parts``; the base class applies the height change and the
target jump, and ``sample_grasp`` the grasp offset, and records them in ``applied_randomization``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy.spatial.transform import Rotation

from tacsim.transforms import Pose
from tasks.perturbations import Requested, grasp_in_tcp

PHASES = ("approach", "pre-contact", "alignment", "interaction", "success")
# The tasks whose alignment is scored apart from their success (the paper's A and I columns).
TWO_PHASE = ("tacsim/LightbulbScrewing-v0", "tacsim/PlugInsertion-v0", "tacsim/PegInHole-v0")
TASKS: dict[str, type] = {}
MAX_STEPS: dict[str, int] = {}


class UnknownTaskError(ValueError):
    """No task is registered under that name."""


def register_task(env_id: str, max_episode_steps: int) -> Callable[[type], type]:
    """Class decorator: record the task under ``env_id`` and register the Gymnasium id.

    Args:
        env_id: ``tacsim/Name-vN``.
        max_episode_steps: control steps before truncation.
    """
    def deco(cls: type) -> type:
        import gymnasium
        if env_id in TASKS and TASKS[env_id] is not cls:
            raise ValueError(f"task id {env_id!r} is registered twice")
        limit = getattr(cls, "eval_max_steps", 0)
        if not (isinstance(limit, int) and limit > 0):
            raise ValueError(f"task {env_id!r} sets no eval_max_steps (its evaluation limit, tasks.base.Task): got "
                             f"{limit!r}")
        from tasks.outcome import DROPPED_STEPS
        lost = getattr(cls, "lost_part_steps", 0)
        if not (isinstance(lost, int) and lost >= DROPPED_STEPS):
            raise ValueError(f"task {env_id!r}: lost_part_steps must be an integer >= {DROPPED_STEPS} "
                             f"(tasks.outcome.DROPPED_STEPS), got {lost!r}")
        TASKS[env_id] = cls
        MAX_STEPS[env_id] = max_episode_steps
        cls.env_id = env_id
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="tasks.env:TacsimEnv", max_episode_steps=max_episode_steps,
                               kwargs={"task": env_id}, disable_env_checker=True)
        return cls
    return deco


def resolve_task(name: str) -> str:
    """Full id from an id or a short name (``PegInHole``, ``peg_in_hole``, ``PegInHole-v0``)."""
    if name in TASKS:
        return name
    key = name.lower().replace("_", "").replace("-", "")
    for env_id in TASKS:
        short = env_id.split("/")[-1]
        if key in (short.lower().replace("-", ""), short.split("-")[0].lower()):
            return env_id
    raise UnknownTaskError(f"unknown task {name!r}; known: {', '.join(TASKS)}")


def check_placement_scale(scale) -> None:
    """``placement_scale`` is a number in [0, 1]: 1 the task's own spread of initial placements, 0 every
    episode placed at the centre of its ranges (the grasp offsets still vary)."""
    ok = isinstance(scale, (int, float)) and not isinstance(scale, bool) and 0.0 <= float(scale) <= 1.0
    if not ok:
        raise ValueError(f"placement scale must be a number in [0, 1] (1: the task's own ranges), got {scale!r}")


class Task:
    """Base class; see the module docstring for the hooks. ``world`` and ``robot`` are set by the env."""

    env_id: str = ""
    instruction: str = ""
    # Whether the task's own protocol lets go of the part (PegTransfer drops the ring over its post). For
    # every other task success must be achieved while the hand holds the part: the env turns a success
    # with the gel off the part for tasks.outcome.HOLD_STEPS steps into the failure dropped_part.
    releases_part: bool = False
    # Control steps a policy gets in evaluation (`tacsim eval`, the experiment presets) unless overridden:
    # twice the p95 of the scripted expert's successful episode lengths over 50 draws (seeds 1000-1049,
    # `python bench/bench_tasks.py --only limits`, BENCHMARKS.md "Per-task evaluation limits"), rounded up
    # to 10. Each task sets it. The registered max_episode_steps stays the Gymnasium limit and the factory's cap
    # for the experts; an evaluation (a TacsimEnv without Gymnasium's TimeLimit) may run longer than it.
    eval_max_steps: int = 0
    # Control steps with the gel off the held part after which an evaluation with end_lost_part ends the episode
    # as dropped_part (tasks.outcome.part_lost): twice the longest such gap in any successful episode of the
    # second edition's records (experts and policies, three seeds), rounded up to 10, and at least 20 (1 s).
    # Only the lightbulb comes back after letting go (its expert regrasps: 68 steps off the bulb at most).
    lost_part_steps: int = 20
    # The names the task loads its two scene objects under (tasks.base.load_asset): the fixture the part goes to,
    # then the part (the hole board and the peg). The pose record (tacsim.scene_record) files their poses under
    # these names, which is how a policy's privileged auxiliary target finds them (policy.family.privileged).
    scene_objects: tuple[str, str] = ()

    def __init__(self, placement_scale: float = 1.0, **kwargs: Any):
        if kwargs:
            raise TypeError(f"{type(self).__name__} got unknown options {sorted(kwargs)}")
        check_placement_scale(placement_scale)
        self.placement_scale = float(placement_scale)
        self.world = None
        self.robot = None
        self.step_count = 0
        self.ever_aligned = False
        self.requested = Requested()
        self.applied_randomization: list[str] = []
        self.applied_perturbations: dict = {}
        self.height_delta_m = 0.0
        self.target_jump_step: int | None = None
        self.target_shift_m = np.zeros(2)
        self._table_dz = 0.0

    @property
    def held_body(self):
        """The body the hand holds (the gel's contact with it is what "held" means for the drop test), or None
        for a task without one (then any gel contact counts)."""
        return getattr(self, "part_body", None)

    # -- perturbations ---------------------------------------------------------------------------
    perturbations: tuple[str, ...] = ()        # which of grasp / target / height this task applies
    grasp_limits = (5.0, 5.0, 10.0)            # |along jaw| mm, |along fingers| mm, |tilt| deg
    nominal_episode_steps = 100                # N of the target jump's time fraction
    # The work surface: (body attribute, asset attribute, pose attribute) of each body that moves
    # with the target (height change, target jump).
    surface_parts: tuple[tuple[str, str, str], ...] = ()

    def begin_episode(self, options: dict | None) -> None:
        """Called by the env's reset before ``initialize_episode``: parse the draw, forget the last
        episode's perturbations, put the table back."""
        self.requested = Requested.from_options(options)
        self.applied_randomization = []
        self.applied_perturbations = {}
        self.height_delta_m = 0.0
        self.target_jump_step = None
        self.target_shift_m = np.zeros(2)
        self._set_table_dz(0.0)

    def apply_reset_perturbations(self) -> None:
        """Called by the env's reset after ``initialize_episode``: height change, jump schedule."""
        req = self.requested
        if req.height_mm is not None and "height" in self.perturbations:
            d = req.height_mm / 1000.0
            self._shift_surface(np.array([0.0, 0.0, d]))
            self._set_table_dz(min(d, 0.0))
            self.height_delta_m = d
            self.applied_perturbations["height"] = {"delta_mm": req.height_mm}
            self.applied_randomization.append("perturb.height")
        if req.target is not None and "target" in self.perturbations:
            dx, dy, f = req.target
            self.target_jump_step = max(1, int(round(f * self.nominal_episode_steps)))
            self.applied_perturbations["target"] = {"displacement_mm": [dx, dy], "step": self.target_jump_step}
            self.applied_randomization.append("perturb.target")

    def after_env_step(self) -> None:
        """Called by the env after each control step (``step_count`` already counts it)."""
        if self.target_jump_step is not None and self.step_count == self.target_jump_step:
            dx, dy, _ = self.requested.target
            d = np.array([dx, dy, 0.0]) / 1000.0
            self._shift_surface(d)
            self.target_shift_m = self.target_shift_m + d[:2]

    def _shift_surface(self, d: np.ndarray) -> None:
        for body_attr, asset_attr, pose_attr in self.surface_parts:
            pose = getattr(self, pose_attr)
            new = Pose(np.asarray(pose.p, float) + d, pose.q)
            setattr(self, pose_attr, new)
            set_asset_pose(self.world, getattr(self, body_attr), getattr(self, asset_attr), new)
        self.on_surface_moved(d)

    def on_surface_moved(self, d: np.ndarray) -> None:
        """Hook: the work surface moved by ``d`` (m, world); update task state tied to it."""

    def _set_table_dz(self, dz: float) -> None:
        if dz == self._table_dz or self.world is None or "table" not in self.world.bodies:
            return
        table = self.world.bodies["table"]
        p, q = self.world.pb.getBasePositionAndOrientation(table.uid)
        self.world.set_pose(table, Pose.from_xyzw([p[0], p[1], p[2] + dz - self._table_dz], q))
        self._table_dz = dz

    def sample_grasp(self, rng, offset_mm: tuple[float, float], tilt_deg: float, grasp_depth_m: tuple[float, float]):
        """Object asset frame in the tcp frame: object z = -tcp z (pointing down), shifted along the
        jaw (tcp x) and the fingers (tcp z), tilted about the closing axis (tcp y). The nominal
        offsets are always drawn (same rng stream); a requested grasp perturbation replaces them."""
        dx = rng.uniform(-offset_mm[0], offset_mm[0]) / 1000.0
        dz = rng.uniform(*grasp_depth_m)
        tilt = math.radians(rng.uniform(-tilt_deg, tilt_deg))
        if "grasp" in self.perturbations:
            dx, dz, tilt, applied = grasp_in_tcp(dx, dz, tilt, grasp_depth_m, self.requested.grasp, self.grasp_limits)
            if applied is not None:
                self.applied_perturbations["grasp"] = applied
                self.applied_randomization.append("perturb.grasp")
        self.grasp_offsets = (dx, dz, tilt)
        return Pose.from_rotation([0, 0, 0], Rotation.from_euler("y", tilt)) * \
            Pose.from_rotation([dx, 0.0, dz], Rotation.from_euler("x", math.pi))

    def placement(self, rng, low: float, high: float, size: int | None = None):
        """One draw of the episode's initial placement (where the target sits, where the hand starts):
        uniform in [low, high], shrunk about the range's centre by ``placement_scale``.

        The rng draws the same numbers at every scale, so an episode's other draws (the grasp offset,
        the expert's noise) do not change with it; at scale 1 the draw is returned untouched, so the
        task's own episodes are bit-identical to those of a task without the option."""
        u = rng.uniform(low, high, size)
        if self.placement_scale == 1.0:
            return u
        mid = 0.5 * (low + high)
        return mid + self.placement_scale * (u - mid)

    # -- hooks ---------------------------------------------------------------------------------
    def load_scene(self, world, robot) -> None:
        raise NotImplementedError

    def initialize_episode(self, rng: np.random.Generator, options: dict | None) -> None:
        raise NotImplementedError

    def substep(self) -> None:
        """Called before every physics step (after the robot's controller)."""

    def after_control_step(self) -> None:
        """Called once per control step, after physics and before evaluate()."""

    def evaluate(self) -> dict:
        raise NotImplementedError

    def make_expert(self, rng: np.random.Generator):
        raise NotImplementedError

    def contact_readings(self) -> dict:
        """Extra contact readings for ``info`` (the env adds the tactile ones)."""
        return {}

    def camera_targets(self) -> dict[str, tuple]:
        """(eye, target) of the fixed cameras, world metres."""
        return {"base": ((1.05, 0.0, 0.32), (0.5, 0.0, 0.04)), "side": ((0.5, -0.55, 0.28), (0.5, 0.0, 0.04))}


# -- shared helpers ---------------------------------------------------------------------------------
DOWN = Rotation.from_euler("x", math.pi)  # tcp z (fingers) pointing at the table


def load_asset(world, built, name: str, pose: Pose = Pose(), fixed: bool = False):
    """Load a ``BuiltAsset`` through the World (mirrored in SAPIEN) with its asset frame at ``pose``;
    set PyBullet's collision margin as ``assets.load_pybullet`` does (sub-mm clearances)."""
    import assets
    pos, orn = assets.asset_to_base(built, pose.p, pose.q_xyzw)
    body = world.load_urdf(built.urdf, name, pose=Pose.from_xyzw(pos, orn), fixed_base=fixed)
    for link in body.links:
        world.pb.changeDynamics(body.uid, link, collisionMargin=assets.PYBULLET_COLLISION_MARGIN_M)
    return body


def set_asset_pose(world, body, built, pose: Pose) -> None:
    import assets
    pos, orn = assets.asset_to_base(built, pose.p, pose.q_xyzw)
    world.set_pose(body, Pose.from_xyzw(pos, orn))


def asset_pose(world, body, built) -> Pose:
    """World pose of a body's asset frame."""
    # base * (root link in asset)^-1, as assets.base_to_asset computes it, in quaternion arithmetic:
    # the experts ask for this several times a step, and scipy's matrix round trip cost ~0.5 ms each.
    p, q = world.pb.getBasePositionAndOrientation(body.uid)
    lp, lq = built.link_in_asset()
    return Pose.from_xyzw(p, q) * Pose.from_xyzw(lp, lq).inv()


def grasp_in_hand(task: Task, body, built, obj_in_tcp: Pose, tcp_pose: Pose, width_m: float,
                  settle_steps: int = 6) -> None:
    """Start an episode with an object held: arm by IK at ``tcp_pose``, object at
    ``tcp_pose * obj_in_tcp``, fingers at ``width_m`` then closed, a few control steps to settle."""
    robot, world = task.robot, task.world
    robot.reset(tcp_pose=tcp_pose, gripper_width_m=width_m + 0.0005)
    set_asset_pose(world, body, built, tcp_pose * obj_in_tcp)
    robot.set_gripper(-1.0)
    for _ in range(settle_steps):
        run_control_step(task)
    robot.set_target(robot.tcp_pose())


def run_control_step(task: Task) -> None:
    """One control step of physics: controller + task mechanics before every physics step."""
    world, robot = task.world, task.robot
    for _ in range(world.config.substeps):
        robot.substep()
        task.substep()
        world.pb.stepSimulation()
    world.control_steps += 1
    task.after_control_step()


def action_towards(robot, pose: Pose, grip: float, max_speed: float = 1.0) -> np.ndarray:
    """The 7-d action that moves the controller target toward ``pose`` (clipped to ``max_speed``)."""
    c = robot.config
    dp = (pose.p - robot.target.p) / c.max_delta_pos_m
    n = np.linalg.norm(dp)
    if n > max_speed:
        dp *= max_speed / n
    dr = (pose.rotation * robot.target.rotation.inv()).as_rotvec() / c.max_delta_rot_rad
    m = np.linalg.norm(dr)
    if m > 1.0:
        dr /= m
    return np.concatenate([dp, dr, [grip]]).astype(np.float32)


@dataclass
class Expert:
    """Base of the scripted experts: ``act(obs, info) -> action``; ``stage`` names what it does."""

    task: Task
    rng: np.random.Generator
    stage: str = "start"

    def act(self, obs: dict, info: dict) -> np.ndarray:
        raise NotImplementedError
