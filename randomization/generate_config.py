"""The generate command's config (`GenerateConfig`: everything that determines a dataset) and what of it
is the command's identity: the fields a resume compares, with the values of fields added later that a
stored config without them had."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from randomization.dataset.video import LOSSLESS_PRESETS
from randomization.specs import RandomizationSpec
from tacsim.view_cameras import CAMERA_VIEWS, DEFAULT_CAMERA_SIZE

MODES = ("full", "cmp")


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
            if v not in CAMERA_VIEWS:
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
        views = CAMERA_VIEWS if self.mode == "full" else self.cmp_views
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


def command_identity(config: dict) -> dict:
    """A stored command's identity: its fields with the ADDED_FIELDS defaults, less NOT_IDENTITY."""
    return {k: v for k, v in {**ADDED_FIELDS, **config}.items() if k not in NOT_IDENTITY}


def stored_draw_budget(config: dict) -> int:
    """The draw budget a stored command ran with (GenerateConfig.draw_budget of it)."""
    return config_from_dict({**ADDED_FIELDS, **config}).draw_budget
