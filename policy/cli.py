"""Verbs of the policy package: `tacsim train tactile-ae|cmp|policy`, `tacsim cmp inspect|import-real`,
`tacsim policy info`."""

from __future__ import annotations

import json


PRESETS = ("smoke", "cpu", "paper")


def _by_preset(train_preset, field: str) -> str:
    """'(default: the --preset's: smoke 20, cpu 600, paper 2000)' from the preset configs (their one home)."""
    return "(default: the --preset's: " + ", ".join(f"{p} {getattr(train_preset(p), field)}" for p in PRESETS) + ")"


def _train_args(p) -> None:
    from policy.pretrain.config import train_preset
    p.add_argument("--data", required=True, help="dataset root (LeRobot v3 layout: a tacsim corpus or real data)")
    p.add_argument("--out", required=True, help="checkpoint file; an existing one of the same config is resumed")
    p.add_argument("--preset", choices=PRESETS, default="cpu",
                   help="model and training sizes (paper: the authors' sizes; smoke: tiny, for tests)")
    p.add_argument("--steps", type=int, default=None, help="optimiser steps " + _by_preset(train_preset, "steps"))
    p.add_argument("--batch-size", type=int, default=None, help="frames a step " + _by_preset(train_preset, "batch_size"))
    p.add_argument("--lr", type=float, default=None, help="peak learning rate " + _by_preset(train_preset, "lr"))
    p.add_argument("--seed", type=int, default=None, help="training seed " + _by_preset(train_preset, "seed"))
    p.add_argument("--threads", type=int, default=None, help="torch threads (default 1; 0 = torch's default)")
    p.add_argument("--eval-every", type=int, default=None,
                   help="steps between validations " + _by_preset(train_preset, "eval_every")[:-1]
                        + "; with --steps, a quarter of it)")
    p.add_argument("--feature-norm", choices=("group", "none"), default=None,
                   help="tactile AE normalisation layers (default none; see TactileAEConfig.feature_norm)")
    p.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint at --out and start over")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(sub) -> None:
    from dataclasses import fields

    from policy.family.config import DPConfig, PolicyConfig, obs_preset
    from policy.family.config import train_preset as policy_train_preset
    from policy.pretrain.config import train_preset as pretrain_preset
    chunking = {f.name: f.default for f in fields(PolicyConfig)
                if f.name in ("horizon", "n_action_steps", "privileged_weight")}
    dp_obs_steps = next(f.default for f in fields(DPConfig) if f.name == "n_obs_steps")
    train = sub.add_parser("train", help="train the tactile autoencoder or the Cross-Modal Predictor")
    tsub = train.add_subparsers(dest="model", metavar="MODEL", required=True)
    ae = tsub.add_parser("tactile-ae", help="UniT-style tactile autoencoder (128x160 -> 3x16x20)")
    _train_args(ae)
    ae.set_defaults(func=run_train_ae)
    cmp = tsub.add_parser("cmp", help="Cross-Modal Predictor with contact primitives")
    _train_args(cmp)
    cmp.add_argument("--tactile-ae", default=None,
                     help="a tactile-ae checkpoint to freeze (default: none, the AE trains jointly)")
    cmp.add_argument("--init", default=None, help="a CMP checkpoint to fine-tune from, e.g. sim-pretrained, on real "
                                                  "data (default: none, a fresh initialisation)")
    cmp.add_argument("--views", default=None, help="camera views, comma list (default: the preset's)")
    cmp.add_argument("--episodes", default=None,
                     help="train only on these episode indices, comma list or A-B (default: every episode)")
    cmp.add_argument("--lambda-pred", type=float, default=None,
                     help="weight of the prediction NLL " + _by_preset(pretrain_preset, "lambda_pred"))
    cmp.add_argument("--var-weight", type=float, default=None,
                     help="weight of the log-variance term in the NLL " + _by_preset(pretrain_preset, "var_weight"))
    cmp.add_argument("--image-shift", type=int, default=None,
                     help="random-shift augmentation of the camera images, pixels each way (default 0: off)")
    cmp.set_defaults(func=run_train_cmp)
    pol = tsub.add_parser("policy", help="a policy (ResTacVLA or a baseline) by behaviour cloning on a corpus")
    pol.add_argument("--method", required=True, help="vla, vla-tresnet, vla-tunit, restacvla, restacvla-novq, "
                     "restacvla-nogate, dp, dp-restac")
    pol.add_argument("--data", required=True, help="dataset root (a factory corpus, --mode full)")
    pol.add_argument("--out", required=True, help="policy checkpoint; an existing one of the same method is resumed")
    pol.add_argument("--cmp", default=None,
                     help="frozen CMP checkpoint (default: none; restacvla*, dp-restac need one)")
    pol.add_argument("--tactile-ae", default=None, help="frozen tactile-AE checkpoint (default: none; vla-tunit needs one)")
    pol.add_argument("--encoder", default=None,
                     help="a `vla` checkpoint trained end to end on the corpus: its observation side becomes this "
                          "method's frozen prefix, and the method trains on cached per-frame features (default: none, "
                          "everything trains)")
    pol.add_argument("--preset", choices=PRESETS, default="cpu",
                     help="model and training sizes (cpu: this 2-core machine; paper: openpi-like widths, GPU)")
    pol.add_argument("--steps", type=int, default=None,
                     help="optimiser steps " + _by_preset(policy_train_preset, "steps"))
    pol.add_argument("--seed", type=int, default=0)
    pol.add_argument("--threads", type=int, default=None, help="torch threads (default 1; 0 = torch's default)")
    pol.add_argument("--task", default=None, help="train on this task only (default: one policy over every task)")
    pol.add_argument("--horizon", type=int, default=None, help=f"actions per chunk H (default {chunking['horizon']})")
    pol.add_argument("--n-action-steps", type=int, default=None, help=f"actions executed before re-planning (default {chunking['n_action_steps']})")
    pol.add_argument("--action-space", choices=("target", "target-tcp", "delta"), default="target",
                     help="target: the controller target after each action and a gripper bit, with the preload in "
                          "the state (docs/policy.md); target-tcp: the same relative to the TCP at the query; delta: the env's delta action (the interface before issue 30, "
                          "to compare) (default: target)")
    pol.add_argument("--privileged-weight", type=float, default=None,
                     help="weight of an auxiliary loss predicting the task's fixture and part positions relative to "
                          "the TCP from the image features (policy.family.privileged; needs the pose record) "
                          f"(default: {chunking['privileged_weight']}, off)")
    pol.add_argument("--n-obs-steps", type=int, default=None, choices=(1, 2),
                     help="Diffusion Policy only: observations it conditions on, 2 (t-1 and t, the reference's) or 1 "
                          f"(t alone) (default {dp_obs_steps})")
    pol.add_argument("--image-size", type=int, default=None,
                     help="square size the camera frames are resized to, pixels (default: the --preset's: "
                          + ", ".join(f"{p} {obs_preset(p).image_size}" for p in PRESETS)
                          + "); above the corpus's camera size adds no detail")
    pol.add_argument("--keep-every", type=int, default=None,
                     help="also keep the checkpoint of every N-th step as OUT.stepN.pt (a learning curve; default: "
                          "only the latest)")
    pol.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint at --out and start over")
    pol.add_argument("--quiet", action="store_true", help="no progress bar")
    pol.set_defaults(func=run_train_policy)

    c = sub.add_parser("cmp", help="inspect a trained CMP; import real recordings")
    csub = c.add_subparsers(dest="action", metavar="ACTION", required=True)
    ins = csub.add_parser("inspect", help="per-frame primitives, sigma, phase; t-SNE, sigma and reconstruction plots")
    ins.add_argument("ckpt")
    ins.add_argument("--data", required=True, help="the dataset to run the CMP over (e.g. its training corpus)")
    ins.add_argument("--out", required=True,
                     help="folder: new, empty, or an earlier inspect's (its own files are replaced)")
    ins.add_argument("--tsne-points", type=int, default=1500)
    ins.set_defaults(func=run_inspect)
    imp = csub.add_parser("import-real", help="plain folder of real recordings -> dataset "
                                              "(see policy/pretrain/realdata.py)")
    imp.add_argument("src", help="the recordings: one folder per episode")
    imp.add_argument("--out", required=True, help="the dataset to write: a new or empty folder")
    imp.add_argument("--fps", type=float, default=None,
                     help="frame rate (default: each episode's meta.json fps, else 15)")
    imp.set_defaults(func=run_import)

    pc = sub.add_parser("policy", help="inspect a trained policy")
    psub = pc.add_subparsers(dest="action", metavar="ACTION", required=True)
    info = psub.add_parser("info", help="method, sizes, parameter count, data and normalisation stats")
    info.add_argument("ckpt")
    info.set_defaults(func=run_policy_info)


def _episodes(text: str | None) -> list[int] | None:
    if not text:
        return None
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return out


def _check_steps(args) -> None:
    # TrainConfig allows 0 (a checkpoint at its initialisation, for tests); from the command line it is a slip.
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps must be at least 1, got {args.steps} (0 would write an untrained checkpoint)")


def _train_cfg(args):
    from policy.pretrain import config as C

    _check_steps(args)
    t = C.train_preset(args.preset)
    over = {"steps": args.steps, "batch_size": args.batch_size, "lr": args.lr, "seed": args.seed,
            "num_threads": args.threads, "eval_every": args.eval_every,
            "lambda_pred": getattr(args, "lambda_pred", None), "var_weight": getattr(args, "var_weight", None),
            "image_shift_px": getattr(args, "image_shift", None)}
    t = C.replace(t, **{k: v for k, v in over.items() if v is not None})
    if args.steps is not None and args.eval_every is None:
        t = C.replace(t, eval_every=max(1, t.steps // 4), save_every=max(1, min(t.save_every, t.steps)))
    return t


def _print(metrics: dict) -> None:
    print(json.dumps({k: (round(v, 5) if isinstance(v, float) else v) for k, v in metrics.items()}, indent=1))


def run_train_ae(args) -> int:
    from policy.pretrain import config as C
    from policy.pretrain.trainer import train_tactile_ae

    cfg = C.tactile_preset(args.preset)
    if args.feature_norm:
        cfg = C.replace(cfg, feature_norm=args.feature_norm)
    m = train_tactile_ae(args.data, args.out, cfg, _train_cfg(args), fresh=args.fresh, progress=not args.quiet)
    _print(m)
    print(f"checkpoint: {args.out}  metrics: {args.out}.metrics.json")
    return 0


def run_train_cmp(args) -> int:
    from policy.pretrain import config as C
    from policy.pretrain.trainer import train_cmp

    cfg = C.cmp_preset(args.preset)
    if args.views:
        cfg = C.replace(cfg, views=tuple(v.strip() for v in args.views.split(",") if v.strip()))
    if args.feature_norm:
        cfg = C.replace(cfg, tactile=C.replace(cfg.tactile, feature_norm=args.feature_norm))
    m = train_cmp(args.data, args.out, cfg, _train_cfg(args), tactile_ae=args.tactile_ae, init=args.init,
                  fresh=args.fresh, progress=not args.quiet, episodes=_episodes(args.episodes))
    _print(m)
    print(f"checkpoint: {args.out}  metrics: {args.out}.metrics.json")
    return 0


def run_inspect(args) -> int:
    from policy.pretrain.inspect_cmp import inspect_cmp

    s = inspect_cmp(args.ckpt, args.data, args.out, tsne_points=args.tsne_points)
    _print(s)
    print(f"wrote {args.out}/frames.csv, primitives.npz, summary.json, tsne.png, sigma.png, recon.png")
    return 0


def run_import(args) -> int:
    from policy.pretrain.realdata import import_plain_folder

    info = import_plain_folder(args.src, args.out, fps=args.fps)
    print(f"{args.out}: {info['total_episodes']} episodes, {info['total_frames']} frames")
    return 0


def run_train_policy(args) -> int:
    from policy.family import config as PC
    from policy.family.trainer import train_policy

    PC.check_method(args.method)
    _check_steps(args)
    cfg = PC.method_config(args.method, args.preset, args.action_space)
    over = {k: v for k, v in (("horizon", args.horizon), ("n_action_steps", args.n_action_steps),
                              ("privileged_weight", args.privileged_weight)) if v is not None}
    if args.image_size is not None:
        over["obs"] = PC.replace(cfg.obs, image_size=args.image_size)
    if args.n_obs_steps is not None:
        if cfg.trunk != "dp":
            raise PC.ConfigError(f"--n-obs-steps applies to the Diffusion Policy methods (dp, dp-restac), not {args.method}")
        over["dp"] = PC.replace(cfg.dp, n_obs_steps=args.n_obs_steps)
    if over:
        cfg = PC.replace(cfg, **over)
    train_cfg = None
    extra = {k: v for k, v in (("num_threads", args.threads), ("keep_every", args.keep_every)) if v is not None}
    if extra:
        from policy.family.trainer import resolve_train_config
        train_cfg = PC.replace(resolve_train_config(args.preset, args.steps, args.seed), **extra)
    m = train_policy(args.data, args.out, args.method, args.preset, cmp=args.cmp, tactile_ae=args.tactile_ae,
                     encoder=args.encoder, steps=args.steps, seed=args.seed, task=args.task, fresh=args.fresh, progress=not args.quiet,
                     model_cfg=cfg, train_cfg=train_cfg)
    _print(m)
    print(f"checkpoint: {args.out}  metrics: {args.out}.metrics.json")
    return 0


def policy_info(path) -> dict:
    """A trained policy's summary: method, sizes, parameter counts, data, normalisation stats, last metrics."""
    from pathlib import Path

    from policy.family.model import count_parameters
    from policy.family.runtime import load

    p = load(path)
    run, cfg = p.run, p.cfg
    frozen = run.get("frozen")
    out = {"method": cfg.method, "trunk": cfg.trunk, "preset": run.get("preset"), "step": p.step,
           "params_trainable": count_parameters(p.model),
           "params_frozen": count_parameters(p.model.frozen, False) if p.model.frozen is not None else 0,
           "views": list(cfg.obs.views), "image_size": cfg.obs.image_size, "camera_size": run["camera_size"],
           "tactile": cfg.tactile.kind, "horizon": cfg.horizon, "n_action_steps": cfg.n_action_steps,
           "action_space": cfg.action_space, "width": cfg.token_width,
           "frozen": None if frozen is None else {k: frozen[k] for k in ("kind", "path", "sha256")},
           "data": run["dataset"]["path"], "episodes": run["dataset"]["episodes"], "frames": run["dataset"]["frames"],
           "val_episodes": run["val_episodes"], "global_seeds": run["dataset"]["global_seeds"],
           "instructions": run["instructions"], "stats_tasks": run["stats_tasks"], "stats": run["stats"]}
    mpath = Path(str(path) + ".metrics.json")
    if mpath.is_file():
        out["metrics"] = json.loads(mpath.read_text())["metrics"]
    return out


def run_policy_info(args) -> int:
    print(json.dumps(policy_info(args.ckpt), indent=1))
    return 0
