"""The runner, status and report on the smoke preset's plan, with test doubles for the stage functions
(tests/experiments/fakes.py): the cache across experiments, a kill mid-run, partial write-ups, layout."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments import paper, plan as P, report, results_reading, runner
from experiments.config import load_preset
from experiments.stages import StageError, StageStore
from tests.experiments import fakes

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _reset_calls():
    fakes.calls.clear()


def _run(name, out, seeds=None, functions=fakes.FUNCTIONS):
    return runner.run(name, "smoke", out, seeds=seeds, progress=False, functions=functions, log=lambda *_: None)


def test_all_runs_every_stage_once_and_shares_them(tmp_path):
    out = tmp_path / "exp"
    cfg = load_preset("smoke")
    res = _run("table2", out)
    n2 = res["ran"]
    assert n2 == len(P.plan("table2", cfg, 1))
    res = _run("all", out)
    total = len(P.plan("all", cfg, 1))
    assert res["stages"] == total and res["ran"] == total - n2, "table2's stages must be reused by all"
    assert fakes.calls["demos"] == 1 and fakes.calls["cmp"] == 1 and fakes.calls["tactile-ae"] == 1
    assert fakes.calls["policy"] == len(set(m for t in paper.TABLES.values() for m in t.methods))
    again = _run("all", out)
    assert again["ran"] == 0
    for name in ("table1", "table2", "table3", "fig-primitives", "fig-gate"):
        assert (out / f"{name}.md").is_file() and (out / f"{name}.json").is_file()
    for png in ("fig-primitives.png", "fig-gate.png"):
        assert (out / png).stat().st_size > 1000
    # More seeds add runs, not a redesign: only seed 1's policies and evaluations run.
    fakes.calls.clear()
    res = _run("table3", out, seeds=2)
    assert set(fakes.calls) == {"policy", "eval"} and fakes.calls["policy"] == len(paper.TABLE3.methods)
    assert "2 training seed(s)" in (out / "table3.md").read_text()


def test_table_layout_matches_the_paper(tmp_path):
    out = tmp_path / "exp"
    _run("all", out)
    assert paper.TABLE1.columns == ("Lightbulb-A", "Lightbulb-I", "Plug-A", "Plug-I", "Peg-A", "Peg-I", "Transfer",
                                    "Wiping", "Avg")
    md = (out / "table1.md").read_text().splitlines()
    head = next(i for i, l in enumerate(md) if l.startswith("| Method"))
    assert md[head] == "| Method | " + " | ".join(paper.TABLE1.columns) + " |"
    rows = md[head + 2: head + 2 + len(paper.TABLE1.methods)]
    assert [r.split("`")[1] for r in rows] == ["vla", "dp", "vla-tresnet", "vla-tunit", "dp-restac", "restacvla"]
    assert rows[-1].rstrip(" |").endswith("(62.8)") and "(56.0)" in rows[-1]
    # The reference row: the scripted expert on the same draws (the doubles' expert always succeeds), last.
    ref = md[head + 2 + len(paper.TABLE1.methods)]
    assert ref.startswith(f"| *{paper.REFERENCE_LABEL}* |") and [c.split(" ")[1] for c in ref.split("|")[2:-1]] == ["100.0"] * len(paper.TABLE1.columns)
    # Force in contact per method against the expert's on the same draws.
    force = md[md.index("## How hard the policies press"):]
    assert any(l.startswith("| *expert* | PegInHole-v0 | nominal |") and l.rstrip(" |").endswith("1.00")
               for l in force)
    assert any(l.startswith("| `vla` | PegInHole-v0 | nominal |") for l in force)
    t3 = (out / "table3.md").read_text()
    assert "| Method | Dynamic | Height (+) | Height (-) | Grasp |" in t3
    t2 = (out / "table2.md").read_text()
    assert "| Method | Plug-I | Wiping | Avg |" in t2 and "(33.3)" in t2
    with open(out / "table1.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == (len(paper.TABLE1.methods) + 1) * len(paper.TABLE1.columns)  # with the expert's row
    assert {r["method"] for r in rows} == set(paper.TABLE1.methods) | {paper.REFERENCE}
    # Each cell is one episode of the doubles: the CSV's counts are what the records say.
    st = P.Planner(load_preset("smoke")).evaluation("vla", 0, paper.PLUG, "nominal")
    rec = report.episode_records(StageStore(out), st)[0]
    cell = next(r for r in rows if r["method"] == "vla" and r["column"] == "Plug-A")
    assert (int(cell["k"]), int(cell["n"])) == (int(rec["aligned"]), 1)
    # Failure reasons: every failed vla episode of the five evaluations once (A and I share one).
    js = json.loads((out / "table1.json").read_text())
    failed = sum(1 - int(r["success"]) for t in paper.TASKS
                 for r in report.episode_records(StageStore(out), P.Planner(load_preset("smoke")).evaluation("vla", 0, t, "nominal")))
    assert sum(js["failures"]["vla"].values()) == failed and "## How the failed episodes ended" in "\n".join(md)
    # One episode a cell (the doubles give restacvla 0.9 and vla 0.1): nothing can be significant.
    assert "**No difference is significant**" in "\n".join(md)
    for part in ("preset `smoke`", "machine:", "episodes per cell", "wall time", "corpus `demos-1x5` (demos): 5 episodes stored"):
        assert part in "\n".join(md)


def test_refuses_foreign_or_mismatched_folders(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(runner.ExperimentFolderError, match="not an experiment folder"):
        _run("table1", foreign)
    assert (foreign / "notes.txt").read_text() == "mine" and len(list(foreign.iterdir())) == 1
    out = tmp_path / "exp"
    _run("fig-primitives", out)
    with pytest.raises(runner.ExperimentFolderError, match="holds a 'smoke' experiment"):
        runner.run("table1", "cpu", out, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None)
    with pytest.raises(ValueError, match="unknown experiment"):
        _run("table9", out)
    with pytest.raises(runner.ExperimentFolderError, match="no experiment.json"):
        runner.status(tmp_path / "nothing")


def test_status_and_report_on_a_partial_run(tmp_path):
    out = tmp_path / "exp"
    evals = {"n": 0}

    def flaky_eval(st, work, deps):
        evals["n"] += 1
        if evals["n"] == 4:
            (work / "eval").mkdir(exist_ok=True)
            raise RuntimeError("simulated crash")
        return fakes.fake_eval(st, work, deps)

    with pytest.raises(Exception, match="simulated crash"):
        _run("table1", out, functions={**fakes.FUNCTIONS, "eval": flaky_eval})
    assert "- (" in (out / "table1.md").read_text(), "a failed run still writes up what it finished"
    s = runner.status(out)
    n = len(P.plan("table1", load_preset("smoke"), 1))
    # Table I runs vla first: the demos, the shared encoder, vla's policy and its first three evaluations are done.
    assert s["totals"] == {"done": 6, "running": 0, "left": n - 6}
    text = runner.format_status(s)
    assert "resumes a partial run" in text and "left" in text and "to go" in text
    left = [r for r in s["stages"] if r["state"] == "left"]
    assert all(r["seconds"] is not None and r["seconds"] > 0 for r in left), "every stage left has an estimate"
    written = runner.report(out)
    assert "table1.md" in written
    md = (out / "table1.md").read_text()
    assert "- (" in md, "cells not run yet read '-'"
    assert "not done" in md
    # The same command finishes the rest without redoing anything.
    fakes.calls.clear()
    res = _run("table1", out)
    assert res["ran"] == n - 6 and fakes.calls.get("demos", 0) == 0 and fakes.calls.get("encoder", 0) == 0
    assert runner.status(out)["totals"] == {"done": n, "running": 0, "left": 0}


def test_kill_mid_run_then_the_same_command_finishes(tmp_path):
    out = tmp_path / "exp"
    env = {**os.environ, "TACSIM_TEST_FAKE_SLEEP": "0.05", "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-m", "tests.experiments.fakes", "all", "smoke", str(out)], cwd=ROOT,
                             env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    store = StageStore(out)
    deadline = time.time() + 120
    while time.time() < deadline:
        done = list((out / "stages").glob("eval/*/stage.json")) if (out / "stages").exists() else []
        partial = list((out / "stages").glob("eval/.*.partial/eval/episodes.jsonl")) if done else []
        if len(done) >= 5 and partial:
            break
        assert child.poll() is None, child.stderr.read().decode()[-2000:]
        time.sleep(0.01)
    child.send_signal(signal.SIGKILL)
    child.wait()
    before = {r["key"]: r["finished"] for r in store.done_records()}
    assert len(before) >= 1 + 1 + 5  # the demos, vla's policy, its evaluations
    s = runner.status(out)
    assert s["totals"]["running"] == 0 and any(r["partial"] for r in s["stages"])
    res = _run("all", out)
    total = len(P.plan("all", load_preset("smoke"), 1))
    assert res["ran"] == total - len(before)
    after = {r["key"]: r for r in store.done_records()}
    assert len(after) == total
    assert all(after[k]["finished"] == f for k, f in before.items()), "a finished stage was redone"
    resumed = [r for r in after.values() if r["resumed"]]
    assert resumed, "the stage killed mid-way must be resumed from its partial folder"
    for r in resumed:
        lines = (out / "stages" / "eval" / f"{r['label']}-{r['key']}" / "eval" / "episodes.jsonl").read_text().splitlines()
        assert len(lines) == r["inputs"]["episodes"]
    assert not list((out / "stages").glob("*/.*.partial"))


def test_significance_is_stated_not_ranked():
    """restacvla 24/25 against vla 2/25 is significant; 13/25 against 12/25 is not."""
    t = paper.TABLE2
    def data(k_r, k_v):
        arr = lambda k: [np.array([1] * k + [0] * (25 - k))]
        d = {m: {"cells": {c.name: arr(12) for c in t.cells}} for m in t.methods}
        d["restacvla"]["cells"] = {c.name: arr(k_r) for c in t.cells}
        d["vla"]["cells"] = {c.name: arr(k_v) for c in t.cells}
        return d
    nums = report.table_numbers(t, data(24, 2))
    sig = {(c["b"], c["column"]) for c in nums["comparisons"] if c["significant"]}
    assert ("vla", "Plug-I") in sig and ("vla", "Avg") in sig
    assert ("restacvla-novq", "Plug-I") in sig  # 24/25 vs 12/25 too
    nums = report.table_numbers(t, data(13, 12))
    assert not any(c["significant"] for c in nums["comparisons"])
    assert "No difference is significant" in "\n".join(report.comparison_markdown(nums))
    row = nums["rows"]["restacvla"]
    assert row["Avg"]["rate"] == pytest.approx(13 / 25) and row["Avg"]["lo"] < 13 / 25 < row["Avg"]["hi"]
    assert row["Avg"]["paper"] == 60.0


def test_gate_by_phase_from_records():
    from experiments import figures

    recs = [{"episode": 0, "success": True, "phase_per_step": ["approach"] * 5 + ["alignment"] * 5,
             "chunks": [{"step": 0, "gate": 0.1}, {"step": 4, "gate": 0.2}, {"step": 6, "gate": 0.9},
                        {"step": 8, "gate": None}]}]
    by = figures.gate_by_phase(figures.gate_traces(recs))
    assert by["approach"]["mean"] == pytest.approx(0.15) and by["alignment"]["mean"] == pytest.approx(0.9)
    assert "interaction" not in by


def test_gate_contact_over_free_space_pairs_the_episodes_that_reached_both():
    from experiments import figures

    def rec(i, free, contact):
        return {"episode": i, "success": False, "phase_per_step": ["pre-contact"] * 4 + ["alignment"] * 4,
                "chunks": [{"step": 0, "gate": free}, {"step": 2, "gate": free}, {"step": 4, "gate": contact}]}

    only_free = {"episode": 9, "success": False, "phase_per_step": ["approach"] * 4, "chunks": [{"step": 0, "gate": 0.9}]}
    r = figures.gate_contact_ratio(figures.gate_traces([rec(0, 0.2, 0.4), rec(1, 0.4, 0.8), only_free]))
    assert r["episodes"] == 2 and r["free"] == pytest.approx(0.3) and r["contact"] == pytest.approx(0.6)
    assert r["ratio"] == pytest.approx(2.0) and r["lo"] <= 2.0 <= r["hi"] and r["lo"] > 1.0
    assert figures.gate_contact_ratio(figures.gate_traces([only_free])) is None


def test_cli_verbs(tmp_path, monkeypatch, capsys):
    from experiments import steps
    from tacsim.cli.main import main

    monkeypatch.setattr(steps, "STAGE_FUNCTIONS", fakes.FUNCTIONS)
    out = tmp_path / "exp"
    assert main(["experiment", "run", "table2", "--preset", "smoke", "--out", str(out), "--quiet"]) == 0
    assert "table2.md" in capsys.readouterr().out
    marker = json.loads((out / "experiment.json").read_text())
    assert marker["commands"][-1]["argv"] == f"tacsim experiment run table2 --preset smoke --out {out}"
    assert main(["experiment", "status", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["totals"]["left"] == 0 and s["experiments"] == {"table2": [0]}
    (out / "table2.md").unlink()
    assert main(["experiment", "report", str(out)]) == 0 and (out / "table2.md").is_file()
    assert main(["experiment", "status", str(tmp_path / "none")]) == 2
    assert "not an experiment folder" in capsys.readouterr().err

    def broken(st, work, deps):
        raise RuntimeError("the evaluator is broken\nsecond line")

    monkeypatch.setattr(steps, "STAGE_FUNCTIONS", {**fakes.FUNCTIONS, "eval": broken})
    # One stage at a time, in this process (a local function does not go to a stage process; test_lanes.py
    # has the error from one).
    assert main(["experiment", "run", "table3", "--preset", "smoke", "--out", str(out), "--quiet", "--cores", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the evaluator is broken" in err[0] and "rerun the same command" in err[0]


def test_alignment_drop_is_a_paired_test():
    t = paper.TABLE1
    n = 25
    A = np.array([1] * 20 + [0] * 5)
    I = np.array([1] * 4 + [0] * 21)  # 16 episodes aligned but not completed, none the other way
    d = {m: {"cells": {c.name: [A if c.outcome == "aligned" else I] for c in t.cells}} for m in t.methods}
    drops = report.alignment_drops(t, d)
    assert len(drops) == len(t.methods) * 3  # lightbulb, plug, peg
    one = drops[0]
    assert (one["aligned_not_done"], one["done_not_aligned"], one["n"]) == (16, 0, n)
    assert one["p"] == pytest.approx(2 * 0.5 ** 16) and all(x["significant"] for x in drops)


def test_status_shows_a_running_stage(tmp_path):
    """A partial stage whose running.json names a live process on this host is `running`, with its
    elapsed time and the rest of its estimate counted in the time left."""
    import socket

    out = tmp_path / "exp"
    _run("fig-primitives", out)
    cfg = load_preset("smoke")
    st = P.Planner(cfg).policy("vla", 0)  # not part of fig-primitives: make it part of the folder's plan
    marker = json.loads((out / "experiment.json").read_text())
    marker["experiments"]["table2"] = 1
    (out / "experiment.json").write_text(json.dumps(marker))
    work = StageStore(out).partial(st)
    work.mkdir(parents=True)
    (work / "running.json").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                                   "started": time.time() - 30}))
    s = runner.status(out)
    row = next(r for r in s["stages"] if r["key"] == st.key)
    assert row["state"] == "running" and 29 < row["seconds"] < 120
    assert s["totals"]["running"] == 1
    assert "running for" in runner.format_status(s)


def test_a_later_seed_runs_in_its_own_folder_and_export_gathers_them(tmp_path):
    """One seed per session: seed 0 in one folder, seed 1 (`--first-seed 1`) in another; `export`
    gathers both into a results folder of small files whose write-ups pool the two seeds."""
    cfg = load_preset("smoke")
    a, b, res = tmp_path / "s0", tmp_path / "s1", tmp_path / "results"
    _run("table3", a)
    fakes.calls.clear()
    runner.run("table3", "smoke", b, seeds=1, first_seed=1, progress=False, functions=fakes.FUNCTIONS,
               log=lambda *_: None)
    # Seed 1 only: its policies and evaluations, and the shared stages again (a fresh folder has none).
    seed1 = P.plan("table3", cfg, (1,))
    assert fakes.calls["policy"] == len(paper.TABLE3.methods)
    assert {st.inputs["seed"] for st in seed1 if st.kind == "policy"} == {1}
    assert runner.requested(json.loads((b / "experiment.json").read_text())) == {"table3": (1,)}

    first = runner.export(a, res)
    second = runner.export(b, res)
    shared = len(set(st.key for st in P.plan("table3", cfg, (0,))) & set(st.key for st in seed1))
    assert second["kept"] == shared > 0, "the demos and pre-training two runs share are kept once"
    assert first["copied"] + second["copied"] == len(P.plan("table3", cfg, (0, 1)))
    assert second["seeds"] == {"table3": (0, 1)}
    # Only small files travel: records and evaluation outputs, no corpora or checkpoints.
    files = [p for p in res.rglob("*") if p.is_file()]
    assert not [p for p in files if p.suffix in (".pt", ".parquet", ".mp4")]
    assert {p.name for p in files if "stages" in p.parts} <= {"stage.json", "episodes.jsonl", "summary.json",
                                                              "primitives.npz"}
    md = (res / "table3.md").read_text()
    assert "2 training seed(s) per method (0, 1)" in md
    # The pooled cells count both seeds' episodes: twice one folder's.
    one = json.loads((a / "table3.json").read_text())["rows"]["restacvla"]
    both = json.loads((res / "table3.json").read_text())["rows"]["restacvla"]
    col = next(iter(one))
    assert both[col]["n"] == 2 * one[col]["n"] and both[col]["seeds"] == 2
    # Run twice, a command is listed once, with its count.
    _run("table3", a)
    assert (a / "table3.md").read_text().count("seeds=1, first_seed=0)`") == 1
    assert "seeds=1, first_seed=0)` (2 runs)" in (a / "table3.md").read_text()
    # Exporting again copies nothing new and changes no number.
    again = runner.export(b, res)
    assert again["copied"] == 0 and json.loads((res / "table3.json").read_text())["rows"]["restacvla"] == both
    assert runner.status(res)["totals"]["left"] == 0


def test_export_shows_a_seed_only_once_all_its_stages_are_done(tmp_path):
    """A folder that runs seed 1 after seed 0 is exported mid-way: the write-ups keep to seed 0, and seed 1 joins
    when a later export finds it whole."""
    a, res = tmp_path / "run", tmp_path / "results"
    _run("table3", a)

    def stop_at_evals(st, work, deps):
        if st.inputs["seed"] == 1001:
            raise RuntimeError("killed")
        return fakes.fake_eval(st, work, deps)

    with pytest.raises(StageError):
        runner.run("table3", "smoke", a, seeds=1, first_seed=1, progress=False,
                   functions={**fakes.FUNCTIONS, "eval": stop_at_evals}, log=lambda *_: None)
    assert runner.requested(json.loads((a / "experiment.json").read_text())) == {"table3": (0, 1)}
    first = runner.export(a, res)
    assert first["seeds"] == {"table3": (0,)}
    assert "1 training seed(s) per method (0)" in (res / "table3.md").read_text()
    assert "first_seed=1" not in (res / "table3.md").read_text(), "seed 1's command is for when seed 1 is shown"
    runner.run("table3", "smoke", a, seeds=1, first_seed=1, progress=False, functions=fakes.FUNCTIONS,
               log=lambda *_: None)  # seed 1 resumed to the end
    assert runner.export(a, res)["seeds"] == {"table3": (0, 1)}
    assert "2 training seed(s) per method (0, 1)" in (res / "table3.md").read_text()
    assert "first_seed=1" in (res / "table3.md").read_text()


def test_export_and_run_refuse_the_wrong_folders(tmp_path):
    a, res = tmp_path / "s0", tmp_path / "results"
    _run("fig-gate", a)
    runner.export(a, res)
    with pytest.raises(runner.ExperimentFolderError, match="exported results"):
        _run("fig-gate", res)
    with pytest.raises(runner.ExperimentFolderError, match="itself an exported results folder"):
        runner.export(res, tmp_path / "other")
    with pytest.raises(runner.ExperimentFolderError, match="is a run folder"):
        runner.export(a, a)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(runner.ExperimentFolderError, match="not empty"):
        runner.export(a, foreign)
    assert (foreign / "notes.txt").read_text() == "mine"
    with pytest.raises(ValueError, match="--first-seed must be >= 0"):
        runner.run("fig-gate", "smoke", tmp_path / "neg", first_seed=-1, progress=False, functions=fakes.FUNCTIONS,
                   log=lambda *_: None)


def test_a_folder_marker_of_the_older_form_reads_as_seeds_0_to_n():
    assert runner.requested({"experiments": {"all": 2, "table3": [0, 2]}})["table3"] == (0, 1, 2)
    assert runner.requested({"experiments": {"all": 2}})["fig-gate"] == (0, 1)


def test_findings_answer_the_papers_questions_from_the_tables(tmp_path):
    """Every question of issue 15 gets a row with the paper's number and a verdict; the doubles' gate
    (0.05 before contact, 0.8 after) must read as rising in contact."""
    from experiments.findings import findings

    out = tmp_path / "exp"
    _run("all", out)
    rows = findings(out)
    claims = {r["claim"] for r in rows}
    assert {"Vision only drops from alignment (A) to interaction (I)", "Each ablation hurts",
            "ResTacVLA beats T-UniT, T-ResNet (and vision only)", "The gate stays low in free space and rises in contact",
            "Under grasp perturbation ResTacVLA keeps its lead"} <= claims
    vs_vla = next(r for r in rows if r["what"] == "`restacvla` vs `vla`, Table I Avg")
    assert "62.8 vs 28.2" in vs_vla["paper"] and "Holm" in vs_vla["measured"]
    gate = next(r for r in rows if r["claim"].startswith("The gate"))
    assert gate["verdict"] == "agrees (the ratio's interval lies above 1)", gate
    ratio = json.loads((out / "fig-gate.json").read_text())["contact_free_ratio"]
    assert ratio["ratio"] == pytest.approx(0.8 / 0.05, rel=0.2) and f"{ratio['ratio']:.2f}x" in gate["measured"]
    assert f"**{ratio['ratio']:.2f}x**" in (out / "fig-gate.md").read_text()
    # The doubles' primitives: contact frames in task clusters, free space in one blob.
    prim = next(r for r in rows if r["claim"].startswith("Free space mixes"))
    assert prim["verdict"] == "agrees", prim
    md = (out / "findings.md").read_text()
    assert "## Each ablation hurts" in md and "findings.md" in (out / "all.md").read_text()


def test_the_gate_verdict_reads_the_paired_ratio_and_its_interval():
    from experiments.findings import _gate

    by = {"approach": {"mean": 0.5, "lo": 0.45, "hi": 0.55, "episodes": 20},
          "alignment": {"mean": 0.5, "lo": 0.45, "hi": 0.55, "episodes": 20}}

    def verdict(ratio, lo, hi):
        r = {"free": 0.5, "contact": 0.5 * ratio, "ratio": ratio, "lo": lo, "hi": hi, "episodes": 20}
        return _gate({"gate_by_phase": by, "contact_free_ratio": r})[0]["verdict"]

    assert verdict(1.6, 1.3, 1.9).startswith("agrees")
    assert verdict(1.1, 0.95, 1.2).startswith("same direction")
    assert verdict(0.98, 0.94, 1.03).startswith("no rise measured")
    assert verdict(0.7, 0.6, 0.8).startswith("disagrees")


def test_findings_verdicts_follow_direction_and_significance():
    from experiments.findings import _method_vs, _separation, _verdict

    assert _verdict(0.3, 20.0, True) == "agrees (significant)"
    assert _verdict(0.3, 20.0, False) == "same direction, not significant"
    assert _verdict(-0.3, 20.0, True).startswith("disagrees")
    assert _verdict(0.0, 20.0, False) == "no difference measured"

    def cell(rate, paper):
        return {"k": int(rate * 25), "n": 25, "rate": rate, "lo": rate / 2, "hi": min(1, rate * 1.5), "paper": paper}

    t = {"rows": {"restacvla": {"Avg": cell(0.6, 62.8)}, "vla": {"Avg": cell(0.0, 28.2)}},
         "comparisons": [{"a": "restacvla", "b": "vla", "column": "Avg", "diff": 0.6, "p": 0.001,
                          "test": "permutation", "significant": True}]}
    (row,) = _method_vs(t, "Table I", "restacvla", ("vla",), "Avg", "claim")
    assert row["verdict"] == "agrees (significant)" and "+60.0 points" in row["measured"]
    zeros = {"rows": {m: {"Avg": cell(0.0, None)} for m in ("vla", "restacvla")}}
    assert _separation(zeros, "Table I", "Avg")[0]["verdict"].startswith("separates nothing")
    assert _separation(t, "Table I", "Avg")[0]["verdict"].startswith("can separate")


def test_findings_name_each_column_where_every_method_scores_zero_or_all():
    from experiments.findings import _flat_columns

    def cell(k, n=10):
        return {"k": k, "n": n, "rate": k / n}

    t = {"columns": ["Peg-A", "Transfer", "Wiping", "Avg"],
         "rows": {"vla": {"Peg-A": cell(3), "Transfer": cell(0), "Wiping": cell(10), "Avg": cell(4)},
                  "dp": {"Peg-A": cell(0), "Transfer": cell(0), "Wiping": cell(10), "Avg": cell(3)}},
         "reference": {"Transfer": cell(9)}}
    rows = {r["what"]: r for r in _flat_columns(t, "Table I")}
    assert set(rows) == {"Table I Transfer", "Table I Wiping"}  # Peg-A separates; Avg is not a column of its own
    assert rows["Table I Transfer"]["measured"] == "every method 0 % (0/10, 0/10); the scripted expert 90.0 %"
    assert rows["Table I Wiping"]["verdict"] == "separates nothing: every method at 100 %"
    assert _flat_columns(None, "Table I") == []
    # With the paper's table, a 0 % column says how close the methods came (the progress rows' closest approach).
    t["columns"], t["rows"] = ["Transfer"], {m: {"Transfer": r["Transfer"]} for m, r in t["rows"].items()}
    t["progress"] = [{"method": m, "task": paper.TRANSFER, "suite": "nominal", "closest_mm": mm}
                     for m, mm in (("vla", 4.2), ("dp", 11.0), ("expert", 0.1))]
    (row,) = _flat_columns(t, "Table I", paper.TABLE1)
    assert row["measured"].endswith("the methods' closest approach to the target's axis 4.2-11.0 mm (median of each "
                                    "method's episodes)")


def test_progress_counts_the_furthest_phase_of_each_episode_once():
    recs = [{"phases_reached": {"approach": 0}, "success": False, "aligned": False},
            {"phases_reached": {"approach": 0, "pre-contact": 5}, "success": False, "aligned": True},
            {"phases_reached": {"approach": 0, "pre-contact": 3, "alignment": 6, "interaction": 9, "success": 12},
             "success": True, "aligned": True}]
    assert [results_reading._furthest_phase(r) for r in recs] == [0, 2, 4]
    data = {m: {"reached": {f"{paper.PEG}|nominal": [0, 2, 4]} if m == "vla" else {}} for m in paper.TABLE1.methods}
    (row,) = report.progress_rows(paper.TABLE1, data)
    assert row["reached"] == {"pre-contact": 2 / 3, "alignment": 2 / 3, "interaction": 1 / 3, "success": 1 / 3}
    assert "| `vla` | PegInHole-v0 | nominal | 3 | 66.7 | 66.7 | 33.3 | 33.3 | - |" in report.progress_markdown([row])
    # With the per-step lateral error recorded: the median over episodes of each one's closest approach.
    data["vla"]["closest"] = {f"{paper.PEG}|nominal": [12.0, 3.5, 0.4]}
    (row,) = report.progress_rows(paper.TABLE1, data)
    assert row["closest_mm"] == 3.5 and report.progress_markdown([row])[-1].endswith("| 3.5 |")


def test_the_write_up_shows_each_policys_held_out_fit(tmp_path):
    out = tmp_path / "exp"

    def policy_with_fit(st, work, deps):
        fakes.fake_checkpoint(st, work, deps)
        return {"val_action_mse": 0.09, "val_action_mse_mean_baseline": 0.12, "val_frames": 128}

    _run("table2", out, functions={**fakes.FUNCTIONS, "policy": policy_with_fit})
    md = (out / "table2.md").read_text()
    assert "## How well each policy fits held-out demonstrations" in md
    assert "| `restacvla-novq` | 0 | 4 | 0.0900 | 0.1200 | 0.75 | 128 |" in md
    rows = json.loads((out / "table2.json").read_text())["fit"]
    assert len(rows) == len(paper.TABLE2.methods) and {r["method"] for r in rows} == set(paper.TABLE2.methods)


def test_a_folder_of_an_older_tacsim_is_still_reported_but_not_run_into(tmp_path, monkeypatch):
    """Stage keys carry the code version of their kind. A folder made before a version was bumped
    (e.g. the corpora's when the default sensor changed) keeps its write-ups: report, status and
    export key its stages with the versions it recorded; running into it is refused."""
    from experiments import stages as S

    out = tmp_path / "old"
    monkeypatch.setattr(S, "STAGE_VERSIONS", {k: 1 for k in S.STAGE_VERSIONS})
    monkeypatch.setattr(runner, "STAGE_VERSIONS", S.STAGE_VERSIONS)
    _run("fig-gate", out)
    marker = json.loads((out / "experiment.json").read_text())
    del marker["stage_versions"]  # folders from before versions were recorded were all version 1
    (out / "experiment.json").write_text(json.dumps(marker))
    monkeypatch.undo()
    assert S.STAGE_VERSIONS["demos"] >= 2, "this test needs a kind whose version moved past 1"
    n = len(P.plan("fig-gate", load_preset("smoke"), 1))
    assert runner.status(out)["totals"] == {"done": n, "running": 0, "left": 0}
    report.write_reports(out)
    assert "Not run yet" not in (out / "fig-gate.md").read_text()
    with pytest.raises(runner.ExperimentFolderError, match=r"made by an older tacsim whose stages differ \(demos 1 -> "):
        _run("fig-gate", out)
    res = runner.export(out, tmp_path / "results")
    assert res["copied"] == n and runner.status(tmp_path / "results")["totals"]["left"] == 0


def test_evaluations_judged_by_an_older_success_test_are_named_and_never_pooled(tmp_path):
    """Issue 29 changed what counts as a success (a part let go that fell in is a drop): the report keeps a
    table to one success test, leaves out (and counts) episodes judged by another, and says so when the
    table's own test is older than today's."""
    out = tmp_path / "exp"
    _run("table2", out)
    store = StageStore(out)
    evals = sorted(p for p in out.rglob("episodes.jsonl"))
    assert len(evals) > 2

    def judged_by_test_1(path):
        recs = [json.loads(x) for x in path.read_text().splitlines()]
        for r in recs:
            r.pop("success_test")
        path.write_text("".join(json.dumps(r) + "\n" for r in recs))
        return len(recs)

    n_old = judged_by_test_1(evals[0])
    report.write_reports(out)
    md = (out / "table2.md").read_text()
    assert f"{n_old} stored evaluation episodes were judged by another success test and are left out" in md
    assert "Made under an older success test" not in md
    for p in evals[1:]:
        judged_by_test_1(p)
    report.write_reports(out)
    md = (out / "table2.md").read_text()
    assert "Made under an older success test** (test 1" in md and "left out" not in md
    assert json.loads((out / "table2.json").read_text())["success_test"] == 1
    _ = store
