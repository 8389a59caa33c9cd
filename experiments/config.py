"""The experiment presets: frozen dataclasses read from `experiments/configs/<preset>.yaml`.

A preset fixes every size of every stage (demonstrations per task, training steps, evaluation
episodes per task); `--seeds N` only adds policy trainings and their evaluations. The resolved
config is stored in the experiment folder (`experiment.json`) and each stage's inputs in its own
`stage.json`, so a write-up always names what produced it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from experiments import paper
from tacsim.view_cameras import DEFAULT_CAMERA_SIZE
from tacsim.plain import to_plain

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
PRESETS = ("smoke", "cpu", "paper")
MODEL_PRESETS = ("smoke", "cpu", "paper")


class ExperimentConfigError(ValueError):
    """A preset file is malformed; the message names the field."""


@dataclass(frozen=True)
class CorpusConfig:
    """A factory corpus (randomization.factory.GenerateConfig without `out`).

    episodes_per_task: the factory's --episodes (demonstrations kept per task; failed expert episodes are
      replaced by further draws up to its draw budget, or stored flagged with keep_failures).
    perturb, dr: randomization groups (randomization.specs: grasp, target, height / visual, physics,
      tactile), drawn with the default ranges of RandomizationSpec.
    """

    episodes_per_task: int
    seed: int = 0
    mode: str = "full"
    perturb: tuple[str, ...] = ()
    dr: tuple[str, ...] = ()
    camera_size: int = DEFAULT_CAMERA_SIZE
    tactile_scale: float = 1.0
    views: tuple[str, ...] = ("wrist",)   # cmp mode only
    max_steps: int | None = None
    shard_size: int = 4
    workers: int = 1
    keep_failures: bool = False        # store failed expert episodes too (flagged), as the factory's --keep-failures
    max_draws: int | None = None       # the factory's draw budget per task (None: its default)


@dataclass(frozen=True)
class CMPCorpusConfig:
    """What the tactile AE and the CMP pre-train on: `demos` (the demonstrations themselves) or
    `generate` (a separate factory corpus, described by `corpus`)."""

    source: str = "demos"
    corpus: CorpusConfig | None = None

    def __post_init__(self):
        if self.source not in ("demos", "generate"):
            raise ExperimentConfigError(f"cmp_corpus.source must be demos or generate, got {self.source!r}")
        if self.source == "generate" and self.corpus is None:
            raise ExperimentConfigError("cmp_corpus.source generate needs a cmp_corpus.corpus section")


@dataclass(frozen=True)
class PretrainConfig:
    """A tactile-AE or CMP training (policy.pretrain.config presets); steps None = the preset's."""

    preset: str
    steps: int | None = None
    seed: int = 0
    use_tactile_ae: bool = True  # CMP only: freeze the trained tactile AE (UniT's latent) instead of a joint AE

    def __post_init__(self):
        if self.preset not in MODEL_PRESETS:
            raise ExperimentConfigError(f"model preset must be one of {', '.join(MODEL_PRESETS)}, got {self.preset!r}")


@dataclass(frozen=True)
class PolicyTrainConfig:
    """Policy trainings (policy.train_policy); `steps` by method name or `default`; per_task False = one
    multi-task policy per method and seed, True = one per task; threads: torch threads per training
    (the policy presets use 1). encoder_steps: train one shared `vla` end to end for this many steps (the
    `encoder` stage, once per experiment) and give every method its frozen prefix, trained on cached
    features (policy.family.frozen_prefix); None: every method trains end to end. feature_copies: augmented
    copies per frame in that cache (None: the training preset's). action_space: what every method predicts
    (policy.family.config.ACTION_SPACES; None: the method config's default). privileged_weight: the auxiliary
    privileged-state loss (PolicyConfig.privileged_weight) of every training that trains its image features: the
    encoder's with encoder_steps, else every method's."""

    preset: str
    steps: dict = field(default_factory=dict)
    per_task: bool = False
    threads: int = 1  # torch threads of a training (not part of a stage's key: it changes speed, not the recipe)
    encoder_steps: int | None = None
    feature_copies: int | None = None
    action_space: str | None = None  # None: policy.family.config.method_config's
    privileged_weight: float = 0.0

    def __post_init__(self):
        from policy.family.config import ACTION_SPACES
        if self.action_space is not None and self.action_space not in ACTION_SPACES:
            raise ExperimentConfigError(f"policy.action_space must be one of {', '.join(ACTION_SPACES)}, got "
                                        f"{self.action_space!r}")
        if not self.privileged_weight >= 0:
            raise ExperimentConfigError(f"policy.privileged_weight must be >= 0, got {self.privileged_weight}")

    def steps_for(self, method: str) -> int | None:
        return self.steps.get(method, self.steps.get("default"))


@dataclass(frozen=True)
class EvalStageConfig:
    """Closed-loop evaluations (policy.eval.EvalConfig). episodes: per task id (or `default`).
    The evaluation seed of training seed s is `seed + s`: every method of one seed meets the same
    episodes (a paired comparison), and no evaluation episode is a training draw (seed differs from
    the corpus's)."""

    episodes: dict
    seed: int = 1000
    workers: int = 1
    max_steps: int | None = None
    execute: int | None = None
    end_lost_part: bool = False

    def episodes_for(self, task: str) -> int:
        n = self.episodes.get(task, self.episodes.get("default"))
        if not isinstance(n, int) or n < 1:
            raise ExperimentConfigError(f"eval.episodes has no positive count for {task} (nor a default)")
        return n


@dataclass(frozen=True)
class FigureConfig:
    tsne_points: int = 1500
    tsne_iters: int = 750
    tsne_seed: int = 0


@dataclass(frozen=True)
class ExperimentConfig:
    """One preset. `estimates`: seconds per unit of work by stage kind (measured; see the YAML),
    used by `tacsim experiment status` until this folder has its own timings."""

    preset: str
    description: str
    tasks: tuple[str, ...]
    demos: CorpusConfig
    cmp_corpus: CMPCorpusConfig
    tactile_ae: PretrainConfig
    cmp: PretrainConfig
    policy: PolicyTrainConfig
    eval: EvalStageConfig
    figures: FigureConfig = field(default_factory=FigureConfig)
    seeds: int = 1
    estimates: dict = field(default_factory=dict)
    # The tasks' spread of initial placements for every corpus and evaluation of the preset
    # (tasks.base.Task.placement): 1 the tasks' own ranges.
    placement_scale: float = 1.0

    def __post_init__(self):
        from tasks.base import check_placement_scale
        try:
            check_placement_scale(self.placement_scale)
        except ValueError as exc:
            raise ExperimentConfigError(f"placement_scale: {exc}") from None
        bad = [t for t in self.tasks if t not in paper.TASKS]
        if bad or not self.tasks:
            raise ExperimentConfigError(f"tasks must be a subset of {', '.join(paper.TASKS)}, got {list(self.tasks)}")
        if self.seeds < 1:
            raise ExperimentConfigError(f"seeds must be >= 1, got {self.seeds}")

    def to_dict(self) -> dict[str, Any]:
        return to_plain(self)


_NESTED = {"demos": CorpusConfig, "cmp_corpus": CMPCorpusConfig, "tactile_ae": PretrainConfig, "cmp": PretrainConfig,
           "policy": PolicyTrainConfig, "eval": EvalStageConfig, "figures": FigureConfig, "corpus": CorpusConfig}


def _build(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise ExperimentConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    known = {f.name for f in fields(cls)}
    bad = sorted(set(data) - known)
    if bad:
        raise ExperimentConfigError(f"unknown field(s) {', '.join(bad)} in {where}; known: {', '.join(sorted(known))}")
    kw = {}
    for k, v in data.items():
        if k in _NESTED and v is not None:
            kw[k] = _build(_NESTED[k], v, f"{where}.{k}")
        elif isinstance(v, list):
            kw[k] = tuple(v)
        else:
            kw[k] = v
    try:
        return cls(**kw)
    except TypeError as exc:  # a required field missing
        raise ExperimentConfigError(f"{where}: {exc}") from None


def from_dict(data: dict, where: str = "config") -> ExperimentConfig:
    return _build(ExperimentConfig, data, where)


def load_preset(name: str) -> ExperimentConfig:
    """The preset `name` (smoke, cpu, paper) from experiments/configs/NAME.yaml."""
    path = CONFIG_DIR / f"{name}.yaml"
    if name not in PRESETS or not path.is_file():
        raise ExperimentConfigError(f"unknown experiment preset {name!r}; use {', '.join(PRESETS)}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ExperimentConfigError(f"{path} is not valid YAML: {exc}") from None
    cfg = from_dict(data, str(path.name))
    if cfg.preset != name:
        raise ExperimentConfigError(f"{path} says preset {cfg.preset!r}; it must say {name!r}")
    return cfg
