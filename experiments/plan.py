"""What each experiment runs: its stages, built from a preset, in the order they run.

Read top to bottom: every experiment needs the demonstrations; tactile methods need the tactile AE
(`vla-tunit`) or the CMP (`restacvla*`, `dp-restac`), which pre-train on the CMP corpus; each
method is trained once per seed; each table cell is an evaluation of one (method, seed, task, suite).
Stages are built through one `Planner`, so an evaluation that two tables share (e.g. `restacvla` on
plug insertion, nominal, in Tables I and II) is one stage with one key, run once.
"""

from __future__ import annotations

import dataclasses

from experiments import paper
from experiments.config import CorpusConfig, ExperimentConfig
from experiments.stages import Stage

EXPERIMENTS = ("table1", "table2", "table3", "fig-primitives", "fig-gate")
NAMES = EXPERIMENTS + ("all",)

# Which pre-trained tactile model each method reads (policy.train_policy's cmp= / tactile_ae=).
NEEDS_CMP = frozenset({"restacvla", "restacvla-novq", "restacvla-nogate", "dp-restac"})
NEEDS_TACTILE_AE = frozenset({"vla-tunit"})


def _spec(perturb, dr) -> dict:
    from randomization.specs import RandomizationSpec

    return RandomizationSpec(perturb=tuple(perturb), dr=tuple(dr)).to_dict()


def _placement(scale: float) -> dict:
    # Only when narrowed: a stage at the tasks' own spread keeps the key it had before the option existed.
    return {"placement_scale": scale} if scale != 1.0 else {}


def _corpus_inputs(c: CorpusConfig, tasks, mode: str, placement_scale: float = 1.0) -> dict:
    # The resolved spec (every range), so a changed default range is a new corpus, not a reused one.
    return {**_placement(placement_scale), "tasks": list(tasks), "episodes_per_task": c.episodes_per_task, "seed": c.seed, "mode": mode,
            "spec": _spec(c.perturb, c.dr), "camera_size": c.camera_size, "tactile_scale": c.tactile_scale,
            "views": list(c.views), "max_steps": c.max_steps, "shard_size": c.shard_size,
            **({"keep_failures": True} if c.keep_failures else {}),
            **({"max_draws": c.max_draws} if c.max_draws is not None else {})}


def _train_inputs(kind: str, preset: str, steps: int | None, seed: int) -> dict:
    from policy.pretrain import config as C

    model = C.tactile_preset(preset) if kind == "tactile-ae" else C.cmp_preset(preset)
    train = C.train_preset(preset)
    steps = train.steps if steps is None else steps
    return {"preset": preset, "steps": steps, "seed": seed,
            "model": C.to_dict(model), "train": C.to_dict(C.replace(train, steps=steps, seed=seed))}


def _policy_inputs(method: str, preset: str, steps: int | None, seed: int, task: str | None,
                   frozen_prefix: bool = False, feature_copies: int | None = None, action_space: str | None = None,
                   privileged_weight: float = 0.0) -> dict:
    # The resolved model and training configs, so a changed preset default is a new policy stage.
    from policy.family import config as PC

    model = PC.method_config(method, preset, **({} if action_space is None else {"action_space": action_space}))
    train = PC.replace(PC.train_preset(preset), seed=seed)
    if frozen_prefix:  # its image features come frozen from the encoder, which took the auxiliary loss
        model = PC.replace(model, prefix="frozen")
        if feature_copies is not None:
            train = PC.replace(train, feature_copies=feature_copies)
    elif privileged_weight:
        model = PC.replace(model, privileged_weight=privileged_weight)
    return {"method": method, "preset": preset, "steps": train.steps if steps is None else steps, "seed": seed,
            "task": task, "model": PC.to_dict(model), "train": PC.to_dict(train)}


class Planner:
    """Builds (and de-duplicates) the stages of one preset; `stages` lists them in run order."""

    def __init__(self, cfg: ExperimentConfig, versions: dict | None = None):
        self.cfg = cfg
        self.versions = versions  # stage code versions by kind (a folder's recorded ones); None: this code's
        self._by_key: dict[str, Stage] = {}
        self.stages: list[Stage] = []

    def _add(self, st: Stage) -> Stage:
        if self.versions is not None:
            st = dataclasses.replace(st, version=self.versions.get(st.kind, 1))
        if st.key not in self._by_key:
            self._by_key[st.key] = st
            self.stages.append(st)
        return self._by_key[st.key]

    # -- data and pre-training -------------------------------------------------------------------
    def demos(self) -> Stage:
        c = self.cfg.demos
        return self._add(Stage("demos", f"demos-{c.episodes_per_task}x{len(self.cfg.tasks)}",
                               _corpus_inputs(c, self.cfg.tasks, "full", self.cfg.placement_scale), (),
                               units=c.episodes_per_task * len(self.cfg.tasks), params={"workers": c.workers}))

    def cmp_corpus(self) -> Stage:
        """The corpus the tactile AE and CMP pre-train on: the demos, or a corpus of its own."""
        cc = self.cfg.cmp_corpus
        if cc.source == "demos":
            return self.demos()
        c = cc.corpus
        return self._add(Stage("cmp-corpus", f"cmp-corpus-{c.episodes_per_task}x{len(self.cfg.tasks)}",
                               _corpus_inputs(c, self.cfg.tasks, c.mode, self.cfg.placement_scale), (),
                               units=c.episodes_per_task * len(self.cfg.tasks), params={"workers": c.workers}))

    def tactile_ae(self) -> Stage:
        t = self.cfg.tactile_ae
        inputs = _train_inputs("tactile-ae", t.preset, t.steps, t.seed)
        return self._add(Stage("tactile-ae", f"tactile-ae-{t.preset}", inputs, (("data", self.cmp_corpus()),),
                               units=inputs["steps"]))

    def cmp(self) -> Stage:
        t = self.cfg.cmp
        inputs = {**_train_inputs("cmp", t.preset, t.steps, t.seed), "use_tactile_ae": t.use_tactile_ae}
        deps = (("data", self.cmp_corpus()),) + ((("tactile_ae", self.tactile_ae()),) if t.use_tactile_ae else ())
        return self._add(Stage("cmp", f"cmp-{t.preset}", inputs, deps, units=inputs["steps"]))

    # -- policies and their evaluations ----------------------------------------------------------
    def encoder(self) -> Stage:
        """The shared observation side: one `vla` trained end to end on the demos (policy.family.frozen_prefix)."""
        p = self.cfg.policy
        inputs = _policy_inputs("vla", p.preset, p.encoder_steps, 0, None, action_space=p.action_space,
                                privileged_weight=p.privileged_weight)
        return self._add(Stage("encoder", f"encoder-vla-{p.preset}", inputs, (("data", self.demos()),),
                               units=inputs["steps"], params={"threads": p.threads}))

    def policy(self, method: str, seed: int, task: str | None = None) -> Stage:
        p = self.cfg.policy
        task = task if p.per_task else None
        steps = p.steps_for(method)
        deps = [("data", self.demos())]
        frozen = p.encoder_steps is not None
        if frozen:
            deps.append(("encoder", self.encoder()))
        if method in NEEDS_CMP:
            deps.append(("cmp", self.cmp()))
        if method in NEEDS_TACTILE_AE:
            deps.append(("tactile_ae", self.tactile_ae()))
        label = f"{method}-s{seed}" + (f"-{task.split('/')[-1]}" if task else "")
        inputs = _policy_inputs(method, p.preset, steps, seed, task, frozen, p.feature_copies, p.action_space,
                                p.privileged_weight)
        return self._add(Stage("policy", label, inputs, tuple(deps), units=inputs["steps"], group=method,
                               params={"threads": p.threads}))

    def evaluation(self, method: str, seed: int, task: str, suite: str) -> Stage:
        """The evaluation of `method` (trained with `seed`) on the draws of seed eval.seed + seed; for
        paper.REFERENCE, the scripted expert on those draws (no policy stage: it reads the task's state)."""
        e = self.cfg.eval
        n = e.episodes_for(task)
        inputs = {"task": task, "suite": suite, "episodes": n, "seed": e.seed + seed, "max_steps": e.max_steps,
                  "execute": e.execute, **_placement(self.cfg.placement_scale),
                  # Added later: off, the key stays what folders made before it hold.
                  **({"end_lost_part": True} if e.end_lost_part else {})}
        label = f"{method}-s{seed}-{task.split('/')[-1]}-{suite}"
        if method == paper.REFERENCE:
            # One action a query (the preset's --execute is a learned policy's chunking, not the expert's), and its
            # own estimate group: it renders nothing, so it must not set the task's learned-policy episode time.
            return self._add(Stage("eval", label, {**inputs, "execute": None, "policy": paper.REFERENCE}, (), units=n,
                                   group=paper.REFERENCE, params={"workers": e.workers}))
        return self._add(Stage("eval", label, inputs, (("policy", self.policy(method, seed, task)),),
                               units=n, group=task, params={"workers": e.workers}))

    def primitives(self) -> Stage:
        f = self.cfg.figures
        return self._add(Stage("primitives", "primitives", {"points": f.tsne_points, "iters": f.tsne_iters,
                                                            "seed": f.tsne_seed, "tasks": list(self.cfg.tasks)},
                               (("cmp", self.cmp()), ("data", self.cmp_corpus())), units=f.tsne_points))

    # -- the experiments -------------------------------------------------------------------------
    def table(self, name: str, seeds) -> None:
        t = paper.TABLES[name]
        for s in seed_list(seeds):
            for m in t.methods + (paper.REFERENCE,):
                for task, suite in dict.fromkeys((c.task, c.suite) for c in t.cells):
                    if task in self.cfg.tasks:
                        self.evaluation(m, s, task, suite)

    def fig_primitives(self, seeds) -> None:
        self.primitives()

    def fig_gate(self, seeds) -> None:
        if paper.GATE_TASK in self.cfg.tasks:
            for s in seed_list(seeds):
                self.evaluation(paper.FIGURE_METHOD, s, paper.GATE_TASK, "nominal")

    def add(self, name: str, seeds) -> None:
        if name == "all":
            for n in EXPERIMENTS:
                self.add(n, seeds)
        elif name in paper.TABLES:
            self.table(name, seeds)
        elif name == "fig-primitives":
            self.fig_primitives(seeds)
        elif name == "fig-gate":
            self.fig_gate(seeds)
        else:
            raise ValueError(f"unknown experiment {name!r}; use one of {', '.join(NAMES)}")


def seed_list(seeds) -> tuple[int, ...]:
    """Training seeds as a sorted tuple: a count n means seeds 0..n-1 (a folder's older form and
    `--seeds n`); an iterable is the seeds themselves (e.g. 1, 2 from `--first-seed 1 --seeds 2`)."""
    if isinstance(seeds, int):
        return tuple(range(seeds))
    return tuple(sorted({int(s) for s in seeds}))


def seed_union(*seeds) -> tuple[int, ...]:
    """Every seed of several seed counts or seed sets (see seed_list), sorted."""
    return seed_list(set().union(*(seed_list(s) for s in seeds)))


def plan(names, cfg: ExperimentConfig, seeds, versions: dict | None = None) -> list[Stage]:
    """The stages of experiments `names` in run order; `seeds` (a count or the seeds, see seed_list)
    for all of them, or a dict of it by experiment; `versions`: the stage code versions to key them by
    (a folder's recorded ones, `folder.folder_versions`), default this code's."""
    pl = Planner(cfg, versions)
    for n in ([names] if isinstance(names, str) else names):
        pl.add(n, seeds[n] if isinstance(seeds, dict) else seeds)
    return pl.stages


def expand(name: str) -> tuple[str, ...]:
    return EXPERIMENTS if name == "all" else (name,)
