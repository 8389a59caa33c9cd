"""`tacsim experiment run all --preset smoke` for real (factory, trainers, policies, evaluator) on a
fresh folder, killed mid-run, looked at with `status` and `report`, then finished by the same command
without redoing a finished stage. Checks the plumbing, not the science (one demonstration per task,
a few training steps, one 6-step evaluation episode per cell)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments import paper, plan as P
from experiments.config import load_preset
from experiments.stages import StageStore

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.slow, pytest.mark.render]
# The policies (policy.train_policy / policy.load) land beside this runner; until then there is nothing
# real to run end to end (the runner itself is tested with stage doubles in test_runner.py).
pytest.importorskip("policy.family.trainer", reason="policy.train_policy is not in this checkout yet")
pytest.importorskip("policy.eval", reason="policy.eval is not in this checkout yet")


def _tacsim(*args, timeout=900):
    return subprocess.run([sys.executable, "-m", "tacsim.cli.main", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "PYTHONPATH": str(ROOT)})


def test_smoke_all_killed_then_resumed(tmp_path):
    out = tmp_path / "exp"
    cmd = [sys.executable, "-m", "tacsim.cli.main", "experiment", "run", "all", "--preset", "smoke", "--out", str(out),
           "--quiet"]
    log = open(tmp_path / "first.log", "w")
    child = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                             env={**os.environ, "PYTHONPATH": str(ROOT)})
    store = StageStore(out)
    deadline = time.time() + 600
    # Kill once the demonstrations, a policy and an evaluation are done and the next stage has begun.
    while time.time() < deadline:
        kinds = [r["kind"] for r in store.done_records()] if (out / "stages").exists() else []
        if "eval" in kinds and list((out / "stages").glob("*/.*.partial")):
            break
        assert child.poll() is None, (tmp_path / "first.log").read_text()[-3000:]
        time.sleep(0.2)
    os.killpg(child.pid, signal.SIGKILL)  # the runner and any worker processes it started
    child.wait()
    before = {r["key"]: r["finished"] for r in store.done_records()}
    assert {"demos", "policy", "eval"} <= {r["kind"] for r in store.done_records()}

    st = _tacsim("experiment", "status", str(out), "--json")
    assert st.returncode == 0, st.stderr
    s = json.loads(st.stdout)
    total = len(P.plan("all", load_preset("smoke"), 1))
    assert s["totals"]["done"] == len(before) and s["totals"]["running"] == 0
    assert s["totals"]["left"] == total - len(before) and s["left_seconds"] > 0
    rep = _tacsim("experiment", "report", str(out))
    assert rep.returncode == 0, rep.stderr
    assert "- (" in (out / "table1.md").read_text()  # cells not evaluated yet

    t0 = time.time()
    again = _tacsim("experiment", "run", "all", "--preset", "smoke", "--out", str(out), "--quiet")
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-3000:]
    after = {r["key"]: r for r in store.done_records()}
    assert len(after) == total
    assert all(after[k]["finished"] == f for k, f in before.items()), "a finished stage was redone"
    print(f"first run {len(before)} stages; resumed run {total - len(before)} stages in {time.time() - t0:.0f} s")

    for name in P.EXPERIMENTS:
        assert (out / f"{name}.md").is_file() and (out / f"{name}.json").is_file()
    md = (out / "table1.md").read_text()
    assert "| Method | " + " | ".join(paper.TABLE1.columns) + " |" in md
    assert "- (" not in md.split("## Which")[0], "every Table I cell has a rate after the resumed run"
    demos = next(r for r in after.values() if r["kind"] == "demos")["result"]
    assert f"{demos['episodes']} episodes stored" in md
    assert (out / "fig-primitives.png").stat().st_size > 1000
    prim = next(r for r in after.values() if r["kind"] == "primitives")["result"]
    assert prim["episodes"] == "held-out" and "episodes the CMP held out" in (out / "fig-primitives.md").read_text()
    gate = json.loads((out / "fig-gate.json").read_text())
    assert gate["episodes"] == load_preset("smoke").eval.episodes_for(paper.LIGHTBULB)
    # restacvla logs a gate per chunk, so the figure is drawn from real values.
    assert gate["episodes_with_gate"] == gate["episodes"] and (out / "fig-gate.png").is_file()
