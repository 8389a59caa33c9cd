"""The stage cache: keys from inputs, atomic commit, resume of a partial stage, refusal to reuse."""

import json
import os

import pytest

from experiments.stages import RECORD, RUNNING, Stage, StageError, StageStore


def _demos(**kw):
    return Stage("demos", "demos", {"episodes": 2, "seed": 0, **kw})


def test_key_depends_on_inputs_and_deps_not_on_label():
    a, b = _demos(), _demos()
    assert a.key == b.key and len(a.key) == 16
    assert Stage("demos", "other-label", dict(a.inputs)).key == a.key
    assert _demos(seed=1).key != a.key
    # Key order in the inputs does not matter; values do.
    assert Stage("demos", "d", {"seed": 0, "episodes": 2}).key == a.key
    p1 = Stage("policy", "p", {"method": "vla"}, (("data", a),))
    p2 = Stage("policy", "p", {"method": "vla"}, (("data", _demos(seed=1)),))
    assert p1.key != p2.key, "a changed upstream stage must give a new downstream stage"
    assert Stage("policy", "p", {"method": "vla"}, (("corpus", a),)).key != p1.key  # the role is part of it


def test_inputs_must_be_json():
    with pytest.raises(TypeError):
        Stage("demos", "d", {"x": object()})
    with pytest.raises(ValueError):
        Stage("nope", "d", {})


def test_execute_commits_atomically_and_skips_done(tmp_path):
    store = StageStore(tmp_path)
    st = _demos()
    ran = []

    def fn(stage, work, deps):
        assert work == store.partial(stage) and work.name.startswith(".")
        assert not store.final(stage).exists()
        (work / "data").mkdir()
        ran.append(1)
        return {"episodes": 2}

    rec = store.execute(st, fn)
    assert store.is_done(st) and not store.partial(st).exists()
    assert rec["result"] == {"episodes": 2} and rec["inputs"] == st.inputs and rec["key"] == st.key
    assert not (store.final(st) / RUNNING).exists()
    assert store.execute(st, fn)["finished"] == rec["finished"]
    assert ran == [1], "a done stage must not run again"
    assert store.output(st) == store.final(st) / "data"


def test_failed_stage_keeps_partial_and_resumes(tmp_path):
    store = StageStore(tmp_path)
    st = _demos()

    def fails(stage, work, deps):
        (work / "half.txt").write_text("first attempt")
        raise RuntimeError("boom")

    with pytest.raises(StageError, match="rerun the same command"):
        store.execute(st, fails)
    assert store.partial(st).is_dir() and not store.is_done(st)
    assert store.running(st) is None

    def resumes(stage, work, deps):
        assert (work / "half.txt").read_text() == "first attempt"  # the earlier attempt's work is there
        return {}

    rec = store.execute(st, resumes)
    assert rec["resumed"] is True and rec["seconds_earlier_attempts"] >= 0


def test_killed_attempt_time_is_counted(tmp_path):
    """A kill leaves running.json with a dead pid: the next attempt adds that attempt's time."""
    store = StageStore(tmp_path)
    st = _demos()
    work = store.partial(st)
    work.mkdir(parents=True)
    import socket
    import time

    (work / RUNNING).write_text(json.dumps({"pid": 2 ** 22 + 12345, "host": socket.gethostname(),
                                            "started": time.time() - 100}))
    f = work / "shard.bin"
    f.write_text("x")
    os.utime(f, (time.time() - 40, time.time() - 40))
    assert store.running(st) is None  # the pid is not alive
    rec = store.execute(st, lambda s, w, d: {})
    assert 55 < rec["seconds_earlier_attempts"] < 65


def test_needs_deps_done(tmp_path):
    store = StageStore(tmp_path)
    p = Stage("policy", "p", {"m": 1}, (("data", _demos()),))
    with pytest.raises(StageError, match="needs data"):
        store.execute(p, lambda s, w, d: {})
    store.execute(_demos(), lambda s, w, d: (w / "data").mkdir() or {})
    seen = {}
    store.execute(p, lambda s, w, d: seen.update(d) or {})
    assert seen == {"data": store.output(_demos())}
    rec = json.loads((store.final(p) / RECORD).read_text())
    assert rec["deps"] == {"data": f"demos/{_demos().name}"}
    # How fast and how busy the machine was as the stage started, and how busy as it ended.
    assert rec["speed_at_start"]["probe_s"] > 0 and rec["speed_at_start"]["load_1min"] >= 0
    assert rec["load_1min_at_end"] >= 0


def test_worker_counts_are_not_part_of_a_key():
    import dataclasses

    from experiments.config import load_preset
    from experiments.plan import plan

    cfg = load_preset("smoke")
    other = dataclasses.replace(cfg, demos=dataclasses.replace(cfg.demos, workers=1),
                                eval=dataclasses.replace(cfg.eval, workers=3),
                                policy=dataclasses.replace(cfg.policy, threads=2))
    assert [s.key for s in plan("all", cfg, 1)] == [s.key for s in plan("all", other, 1)]
    more = dataclasses.replace(cfg, demos=dataclasses.replace(cfg.demos, episodes_per_task=2))
    changed = {s.kind for s, t in zip(plan("all", cfg, 1), plan("all", more, 1)) if s.key != t.key}
    assert changed == {"demos", "tactile-ae", "cmp", "encoder", "policy", "eval", "primitives"}, \
        "everything downstream changes"


def test_placement_scale_reaches_every_corpus_and_evaluation_and_is_checked():
    import dataclasses

    from experiments.config import ExperimentConfigError, from_dict, load_preset
    from experiments.plan import plan

    cfg = load_preset("smoke")
    narrow = dataclasses.replace(cfg, placement_scale=0.25)
    stages = plan("all", narrow, 1)
    for s in stages:
        if s.kind in ("demos", "cmp-corpus", "eval"):
            assert s.inputs["placement_scale"] == 0.25, s.label
    # The tasks' own spread keeps the keys stages had before the option (no field in their inputs).
    assert all("placement_scale" not in s.inputs for s in plan("all", cfg, 1))
    assert {s.kind for s, t in zip(plan("all", cfg, 1), stages) if s.key != t.key} == \
        {"demos", "tactile-ae", "cmp", "encoder", "policy", "eval", "primitives"}
    with pytest.raises(ExperimentConfigError, match=r"placement_scale: placement scale must be a number in \[0, 1\]"):
        from_dict({**cfg.to_dict(), "placement_scale": 2})


def test_the_stage_runners_hand_the_placement_scale_to_the_factory_and_the_evaluation(tmp_path, monkeypatch):
    import dataclasses

    import policy.eval
    import randomization.factory
    from experiments import steps
    from experiments.config import load_preset
    from experiments.plan import Planner

    seen = {}

    def fake_generate(cfg, progress=True):
        seen["generate"] = cfg
        return {"episodes": 1, "frames": 1, "failed": 0}

    def fake_eval(cfg, progress=True, pool=None):
        seen["eval"] = cfg
        return {"tasks": {cfg.tasks[0]: {"episodes": 1, "success": {"rate": 0.0}}}}

    monkeypatch.setattr(randomization.factory, "generate", fake_generate)
    monkeypatch.setattr(policy.eval, "run_eval", fake_eval)
    monkeypatch.setattr(steps, "_per_task", lambda root: {})
    pl = Planner(dataclasses.replace(load_preset("smoke"), placement_scale=0.3))
    steps.run_corpus(pl.demos(), tmp_path, {})
    steps.run_eval(pl.evaluation("vla", 0, "tacsim/PegInHole-v0", "nominal"), tmp_path, {"policy": "p.pt"})
    assert seen["generate"].placement_scale == 0.3 and seen["eval"].placement_scale == 0.3


def test_policy_threads_change_only_the_thread_count(tmp_path, monkeypatch):
    """threads: 2 trains with the recipe train_policy would resolve itself, but two torch threads."""
    import dataclasses

    import policy
    from experiments import steps
    from experiments.config import load_preset
    from experiments.plan import Planner
    from policy.family.trainer import resolve_train_config

    seen = {}
    monkeypatch.setattr(policy, "train_policy", lambda *a, **kw: seen.update(kw) or {"val_action_mse": 1.0})
    cfg = load_preset("smoke")
    for threads in (1, 2):
        c = dataclasses.replace(cfg, policy=dataclasses.replace(cfg.policy, threads=threads))
        st = Planner(c).policy("vla", 0)
        seen.clear()
        steps.run_policy(st, tmp_path, {"data": tmp_path})
        want = dataclasses.replace(resolve_train_config("smoke", st.inputs["steps"], 0), num_threads=threads)
        assert seen["train_cfg"] == want and seen["encoder"] is None


def test_an_encoder_stage_gives_every_method_its_frozen_prefix(tmp_path, monkeypatch):
    """policy.encoder_steps: one shared `vla` trained end to end (the encoder stage, once per experiment), and each
    method's stage depends on it and trains with a frozen prefix."""
    import dataclasses

    import policy
    from experiments import steps
    from experiments.config import load_preset
    from experiments.plan import Planner

    cfg = load_preset("smoke")
    c = dataclasses.replace(cfg, policy=dataclasses.replace(cfg.policy, encoder_steps=3, feature_copies=2))
    plan = Planner(c)
    a, b = plan.policy("vla", 0), plan.policy("dp", 1)
    enc = dict(a.deps)["encoder"]
    assert enc is dict(b.deps)["encoder"] and enc.kind == "encoder" and enc.inputs["steps"] == 3
    assert enc.inputs["model"]["prefix"] == "trained" and a.inputs["model"]["prefix"] == "frozen"
    assert Planner(cfg).policy("vla", 0).key != a.key, "a frozen prefix is another policy stage"
    seen = {}
    monkeypatch.setattr(policy, "train_policy", lambda *a, **kw: seen.update(kw) or {"val_action_mse": 1.0})
    steps.run_policy(a, tmp_path, {"data": tmp_path, "encoder": tmp_path / "enc.pt"})
    assert seen["encoder"] == tmp_path / "enc.pt" and seen["model_cfg"].prefix == "frozen"
    assert seen["train_cfg"].feature_copies == 2


def test_action_space_and_privileged_weight_reach_the_trainings_that_train_image_features():
    """policy.action_space sets every method's; policy.privileged_weight goes to the encoder when there is one (the
    frozen methods cannot take it), else to every method; a bad value is refused by name."""
    import dataclasses

    import pytest

    from experiments.config import ExperimentConfigError, load_preset
    from experiments.plan import Planner

    cfg = load_preset("smoke")
    end = dataclasses.replace(cfg, policy=dataclasses.replace(cfg.policy, action_space="target-tcp", encoder_steps=None,
                                                              privileged_weight=0.5))
    st = Planner(end).policy("vla", 0)
    assert st.inputs["model"]["action_space"] == "target-tcp" and st.inputs["model"]["privileged_weight"] == 0.5
    frozen = dataclasses.replace(end, policy=dataclasses.replace(end.policy, encoder_steps=3))
    a = Planner(frozen).policy("dp", 0)
    enc = dict(a.deps)["encoder"]
    assert enc.inputs["model"]["privileged_weight"] == 0.5 and a.inputs["model"]["privileged_weight"] == 0.0
    assert a.inputs["model"]["action_space"] == enc.inputs["model"]["action_space"] == "target-tcp"
    assert Planner(cfg).policy("vla", 0).inputs["model"]["privileged_weight"] == 0.0
    for bad in ({"action_space": "joint"}, {"privileged_weight": -1.0}):
        with pytest.raises(ExperimentConfigError, match=next(iter(bad))):
            dataclasses.replace(cfg.policy, **bad)


def test_the_cpu_preset_pretrains_on_a_randomized_corpus_and_keeps_the_demos_nominal():
    """Issue 31 requirement 1: the tactile AE, the CMP and the primitives figure read a randomized cmp-mode corpus
    of the factory's; the demonstrations the policies learn from carry no randomization."""
    from experiments.config import load_preset
    from experiments.plan import Planner

    planner = Planner(load_preset("cpu"))
    corpus = planner.cmp_corpus()
    assert corpus.kind == "cmp-corpus" and corpus.inputs["mode"] == "cmp"
    spec = corpus.inputs["spec"]
    assert set(spec["dr"]) == {"visual", "physics", "tactile"} and spec["perturb"] == ["grasp"]
    demos = planner.demos()
    assert demos.inputs["spec"]["dr"] == [] and demos.inputs["spec"]["perturb"] == []
    assert corpus.inputs["tactile_scale"] == demos.inputs["tactile_scale"], "the AE reads the policies' touch size"
    for st in (planner.tactile_ae(), planner.cmp(), planner.primitives()):
        assert dict(st.deps)["data"].key == corpus.key, st.label
    assert all(dict(planner.policy(m, 0).deps)["data"].key == demos.key for m in ("vla", "restacvla", "dp"))


def test_end_lost_part_is_a_new_evaluation_and_off_keeps_the_old_key():
    """The cpu preset ends lost episodes (eval.end_lost_part): its evaluations are new stages, while a preset
    without the field plans the keys folders made before it hold, and their markers still match the preset."""
    import dataclasses

    from experiments import runner
    from experiments.config import load_preset
    from experiments.plan import Planner

    cfg = load_preset("cpu")
    assert cfg.eval.end_lost_part
    off = dataclasses.replace(cfg, eval=dataclasses.replace(cfg.eval, end_lost_part=False))
    on_st, off_st = (Planner(c).evaluation("vla", 0, "tacsim/PegInHole-v0", "nominal") for c in (cfg, off))
    assert on_st.inputs["end_lost_part"] is True and "end_lost_part" not in off_st.inputs
    assert on_st.key != off_st.key
    assert Planner(cfg).policy("vla", 0).key == Planner(off).policy("vla", 0).key  # the trainings are shared
    old = json.loads(json.dumps(off.to_dict()))
    del old["eval"]["end_lost_part"]  # a marker written before the field
    assert runner._identity(old) == runner._identity(json.loads(json.dumps(off.to_dict())))
    assert runner._identity(old) != runner._identity(json.loads(json.dumps(cfg.to_dict())))
