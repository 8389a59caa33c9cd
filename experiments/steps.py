"""The stage functions: one per stage kind, each `fn(stage, workdir, deps) -> result`.

Each calls the library function that does the work (the factory, the trainers, policy.train_policy,
policy.eval.run_eval, the CMP's per-frame outputs and t-SNE) with its output inside `workdir`; all
of them resume from what an earlier, killed attempt left there. `deps` maps each dependency's role
to its output path (a dataset folder, a checkpoint). The result is a small dict stored in stage.json.
"""

from __future__ import annotations

from pathlib import Path

from experiments.stages import OUTPUTS, Stage
from tacsim.plain import to_plain

PROGRESS = {"on": True}  # progress bars of the library functions (the CLI's --quiet turns them off)

# What the trainings import, for the stage processes' server to import once (experiments.lanes): the stage
# functions import their libraries lazily, so a training stage process otherwise paid 3-4 s of imports (torch,
# vector-quantize-pytorch and the torch._dynamo it pulls in) before its first step; the smoke preset's 4-step
# trainings were mostly that. No torch operation runs in the server, so each stage process still sets up its own
# intra-op threads (the stage's thread count).
STAGE_PROCESS_IMPORTS = ("policy.family.trainer", "policy.family.frozen_prefix", "policy.family.encoder",
                         "policy.pretrain.trainer")


def run_corpus(st: Stage, work: Path, deps: dict) -> dict:
    from randomization.factory import GenerateConfig, generate
    from randomization.specs import RandomizationSpec

    i = st.inputs
    cfg = GenerateConfig(tasks=tuple(i["tasks"]), episodes=i["episodes_per_task"], out=str(work / OUTPUTS[st.kind]),
                         seed=i["seed"], spec=RandomizationSpec.from_dict(i["spec"]), mode=i["mode"],
                         workers=st.params.get("workers", 1), shard_size=i["shard_size"], camera_size=i["camera_size"],
                         tactile_scale=i["tactile_scale"], max_steps=i["max_steps"], cmp_views=tuple(i["views"]),
                         # Only when set: the defaults are the factory's own.
                         **{k: i[k] for k in ("keep_failures", "max_draws", "placement_scale") if k in i})
    s = generate(cfg, progress=PROGRESS["on"])
    if s["episodes"] == 0:
        raise RuntimeError(f"the experts kept no demonstration out of {i['episodes_per_task']} per task; "
                           "raise episodes_per_task in the preset")
    return {k: s[k] for k in ("episodes", "frames", "failed")} | {"per_task": _per_task(work / OUTPUTS[st.kind])}


def _per_task(root: Path) -> dict:
    """Per task, from the shard manifests: expert draws, episodes stored, and expert failures (stored
    flagged with keep_failures, else replaced by further draws)."""
    from randomization.dataset.writer import list_manifests

    out: dict = {}
    for m in list_manifests(root):
        t = out.setdefault(m["task"], {"drawn": 0, "stored": 0, "expert_failures": 0})
        t["drawn"] += len(m.get("planned_episodes", []))
        t["stored"] += len(m.get("episodes", []))
        t["expert_failures"] += len(m.get("failed", []))
    return out


def _train_cfg(i: dict):
    from policy.pretrain import config as C

    t = C.from_dict(C.TrainConfig, i["train"])
    # As `tacsim train --steps`: evaluate and save a few times in the run, whatever its length.
    return C.replace(t, eval_every=max(1, min(t.eval_every, t.steps // 4 or 1)), save_every=max(1, min(t.save_every, t.steps)))


def run_tactile_ae(st: Stage, work: Path, deps: dict) -> dict:
    from policy.pretrain import config as C
    from policy.pretrain.trainer import train_tactile_ae

    m = train_tactile_ae(deps["data"], work / OUTPUTS[st.kind], C.from_dict(C.TactileAEConfig, st.inputs["model"]),
                         _train_cfg(st.inputs), progress=PROGRESS["on"])
    return to_plain(m)


def run_cmp(st: Stage, work: Path, deps: dict) -> dict:
    from policy.pretrain import config as C
    from policy.pretrain.trainer import train_cmp

    m = train_cmp(deps["data"], work / OUTPUTS[st.kind], C.from_dict(C.CMPConfig, st.inputs["model"]),
                  _train_cfg(st.inputs), tactile_ae=deps.get("tactile_ae"), progress=PROGRESS["on"])
    return to_plain(m)


def run_policy(st: Stage, work: Path, deps: dict) -> dict:
    """A policy, or the shared encoder (a `vla` trained end to end): the stage's resolved model config, the
    training recipe train_policy resolves from the preset, steps and seed, with the stage's thread count and
    the frozen prefix's cache copies."""
    import policy
    from policy.family import config as PC
    from policy.family.trainer import resolve_train_config

    i = st.inputs
    train = PC.replace(resolve_train_config(i["preset"], i["steps"], i["seed"]),
                       num_threads=st.params.get("threads", 1), feature_copies=PC.from_dict(PC.PolicyTrainConfig, i["train"]).feature_copies)
    m = policy.train_policy(deps["data"], work / OUTPUTS[st.kind], i["method"], preset=i["preset"],
                            cmp=deps.get("cmp"), tactile_ae=deps.get("tactile_ae"), encoder=deps.get("encoder"),
                            steps=i["steps"], seed=i["seed"], task=i["task"], progress=PROGRESS["on"],
                            model_cfg=PC.from_dict(PC.PolicyConfig, i["model"]), train_cfg=train)
    return to_plain(m)


# Evaluation workers kept warm across a run's evaluation stages (46 in `all`): a fresh pair per stage
# paid ~35 CPU-s of renderer set-up each time. The runner closes them when it stops.
_EVAL_POOLS: dict = {}


def _eval_pool(workers: int):
    from policy.eval.runner import eval_pool

    if workers not in _EVAL_POOLS:
        _EVAL_POOLS[workers] = eval_pool(workers)
    return _EVAL_POOLS[workers]


def close_pools() -> None:
    while _EVAL_POOLS:
        _EVAL_POOLS.popitem()[1].close()


def run_eval(st: Stage, work: Path, deps: dict) -> dict:
    from policy.eval import EvalConfig, run_eval as _run

    i = st.inputs
    workers = st.params.get("workers", 1)
    # A learned policy's checkpoint, or the scripted expert the reference rows name (experiments.paper.REFERENCE).
    cfg = EvalConfig(policy=i.get("policy") or str(deps["policy"]), tasks=(i["task"],), episodes=i["episodes"],
                     out=str(work / OUTPUTS[st.kind]), seed=i["seed"], suite=i["suite"], workers=workers,
                     execute=i["execute"], max_steps=i["max_steps"], placement_scale=i.get("placement_scale", 1.0),
                     end_lost_part=i.get("end_lost_part", False))
    s = _run(cfg, progress=PROGRESS["on"], pool=_eval_pool(workers) if workers > 1 else None)
    t = s["tasks"][i["task"]]
    return {"episodes": t["episodes"], "success": t["success"], "alignment": t.get("alignment")}


def run_primitives(st: Stage, work: Path, deps: dict) -> dict:
    """The CMP over every frame of its corpus's held-out episodes (policy.pretrain.metrics.run_cmp, as `tacsim cmp
    inspect`; every episode for a CMP that recorded none), and a seeded t-SNE (policy.pretrain.tsne) of the event
    features h of a subset, stored for the figure."""
    import numpy as np

    from policy.pretrain.data import CMPFrames
    from policy.pretrain.metrics import run_cmp as cmp_frames, summarize
    from policy.common.checkpoint import load_checkpoint
    from policy.pretrain.trainer import load_cmp
    from policy.pretrain.tsne import tsne

    i = st.inputs
    ck = load_checkpoint(deps["cmp"], "cmp")
    model = load_cmp(deps["cmp"])
    held_out = ck["config"]["run"].get("val_episodes") or None  # frames the CMP never trained on
    frames = CMPFrames(deps["data"], model.cfg, episodes=held_out, source_hw=ck["config"]["run"].get("tactile_source_hw"))
    pf = cmp_frames(model, frames, np.arange(len(frames)), var_weight=ck["config"]["train"]["var_weight"])
    summary = summarize(pf, model)
    rng = np.random.default_rng(i["seed"])
    sub = np.sort(rng.choice(len(frames), size=min(i["points"], len(frames)), replace=False))
    emb = tsne(pf["h"][sub], seed=i["seed"], iters=i["iters"])
    out = work / OUTPUTS[st.kind]
    tmp = out.with_name(".tmp-" + out.name)
    with open(tmp, "wb") as f:
        np.savez_compressed(f, embedding=emb, h=pf["h"][sub], index=sub, task=pf["task"][sub], phase=pf["phase"][sub],
                            contact=pf["contact"][sub], code=pf["code"][sub], sigma=pf["sigma"][sub],
                            episode=pf["episode"][sub], frame=pf["frame"][sub])
    tmp.replace(out)
    return to_plain(summary) | {"points": int(len(sub)), "frames": int(len(frames)),
                                "episodes": "held-out" if held_out else "all", "n_episodes": int(len(np.unique(frames.episode)))}


STAGE_FUNCTIONS = {"demos": run_corpus, "cmp-corpus": run_corpus, "tactile-ae": run_tactile_ae, "cmp": run_cmp,
                   "encoder": run_policy, "policy": run_policy, "eval": run_eval, "primitives": run_primitives}
