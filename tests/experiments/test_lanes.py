"""experiments.lanes: stages side by side on the machine's cores, with the stage doubles of fakes.py."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from experiments import lanes, runner
from experiments.stages import StageError, StageStore
from tests.experiments import fakes

ROOT = Path(__file__).resolve().parents[2]


def _run(out, cores, functions):
    return runner.run("fig-gate", "smoke", out, progress=False, functions=functions, log=lambda *_: None, cores=cores)


def _overlap(a: dict, b: dict) -> float:
    return min(a["finished"], b["finished"]) - max(a["started"], b["started"])


def test_one_core_stages_run_side_by_side_and_compute_what_one_at_a_time_computes(tmp_path):
    slow = {**fakes.FUNCTIONS, "encoder": fakes.slow_checkpoint, "tactile-ae": fakes.slow_checkpoint}
    _run(tmp_path / "one", 1, slow)
    _run(tmp_path / "two", 2, slow)
    recs = {d: {r["kind"]: r for r in StageStore(tmp_path / d).done_records()} for d in ("one", "two")}
    assert set(recs["one"]) == set(recs["two"]) and {"encoder", "tactile-ae", "eval"} <= set(recs["two"])
    # Both need only the demonstrations, take one thread each: with two cores they ran at once.
    assert _overlap(recs["two"]["encoder"], recs["two"]["tactile-ae"]) > 0.2
    assert _overlap(recs["one"]["encoder"], recs["one"]["tactile-ae"]) < 0
    # The encoder shared its two cores with the tactile AE; the policy, alone at the end, took both (its key
    # is the same: threads are not part of it).
    assert recs["two"]["encoder"]["params"]["threads"] == 1 and recs["two"]["policy"]["params"]["threads"] == 2
    assert recs["one"]["policy"]["params"]["threads"] == 1
    for kind in recs["one"]:
        assert recs["one"][kind]["key"] == recs["two"][kind]["key"]
        assert recs["one"][kind]["result"] == recs["two"][kind]["result"]
    ev = [next((tmp_path / d / "stages" / "eval").glob("*/eval/episodes.jsonl")).read_text() for d in ("one", "two")]
    assert ev[0] == ev[1]
    md = [[ln for ln in (tmp_path / d / "fig-gate.md").read_text().splitlines() if " UTC by " not in ln and "command:" not in ln]
          for d in ("one", "two")]
    assert md[0] == md[1]  # the write-up, less the line that dates it


def test_a_stage_failing_beside_another_stops_the_run_after_the_other_finished(tmp_path):
    fns = {**fakes.FUNCTIONS, "encoder": fakes.slow_checkpoint, "tactile-ae": fakes.broken_checkpoint}
    with pytest.raises(StageError, match=r"stage tactile-ae/.* failed: RuntimeError: tactile-ae went wrong on purpose"):
        _run(tmp_path / "x", 2, fns)
    store = StageStore(tmp_path / "x")
    done = {r["kind"] for r in store.done_records()}
    assert "encoder" in done and "tactile-ae" not in done and "eval" not in done
    partial = list((tmp_path / "x" / "stages" / "tactile-ae").glob(".*.partial"))
    assert len(partial) == 1 and "went wrong" in (partial[0] / "error.log").read_text()
    _run(tmp_path / "x", 2, fakes.FUNCTIONS)  # fixed: the same command finishes, not redoing the encoder
    assert {r["kind"] for r in store.done_records()} >= {"encoder", "tactile-ae", "cmp", "eval"}


def test_a_stage_asks_for_its_threads_or_workers_at_most_every_core():
    class St:
        def __init__(self, **params):
            self.params = params
    assert lanes.demand(St(threads=1), 2) == 1
    assert lanes.demand(St(workers=2), 2) == 2
    assert lanes.demand(St(workers=8), 2) == 2
    assert lanes.demand(St(), 4) == 1
    with pytest.raises(ValueError, match="--cores must be >= 1"):
        runner.run("fig-gate", "smoke", "/nonexistent/never-made", progress=False, functions=fakes.FUNCTIONS, cores=0)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (exited, not yet reaped by its parent) is gone for this purpose.
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_a_killed_runner_takes_its_stage_processes_with_it_and_the_same_command_resumes(tmp_path):
    out = tmp_path / "exp"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TACSIM_TEST_TRAIN_SLEEP": "60"}
    runner_proc = subprocess.Popen([sys.executable, "-m", "tests.experiments.fakes", "fig-gate", "smoke", str(out),
                                    "1", "2"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline, pids = time.time() + 60, set()
    while time.time() < deadline and len(pids) < 2:  # the encoder and the tactile AE, each in its own process
        assert runner_proc.poll() is None, runner_proc.stderr.read().decode()[-2000:]
        for p in (out / "stages").glob("*/.*.partial/running.json") if (out / "stages").exists() else []:
            try:
                pids.add(int(json.loads(p.read_text())["pid"]))
            except (OSError, ValueError, KeyError):
                pass
        time.sleep(0.05)
    assert len(pids) == 2 and runner_proc.pid not in pids
    runner_proc.send_signal(signal.SIGKILL)  # the runner alone, as an out-of-memory kill would
    runner_proc.wait()
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids), "a stage process outlived its runner"
    assert runner.status(out)["totals"]["running"] == 0
    res = runner.run("fig-gate", "smoke", out, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None, cores=2)
    assert res["ran"] == 5 and {r["kind"] for r in StageStore(out).done_records()} >= {"encoder", "tactile-ae", "eval"}
