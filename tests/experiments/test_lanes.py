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


def _run(out, cores, functions, name="fig-gate"):
    return runner.run(name, "smoke", out, progress=False, functions=functions, log=lambda *_: None, cores=cores)


def _overlap(a: dict, b: dict) -> float:
    return min(a["finished"], b["finished"]) - max(a["started"], b["started"])


def test_one_core_stages_run_side_by_side_and_compute_what_one_at_a_time_computes(tmp_path):
    slow = {**fakes.FUNCTIONS, "encoder": fakes.slow_checkpoint, "tactile-ae": fakes.slow_checkpoint,
            "policy": fakes.slow_checkpoint}
    _run(tmp_path / "one", 1, slow, "table2")
    _run(tmp_path / "two", 2, slow, "table2")
    recs = {d: {r["label"]: r for r in StageStore(tmp_path / d).done_records()} for d in ("one", "two")}
    two = recs["two"]
    assert set(recs["one"]) == set(two)
    trainings = [r for r in two.values() if r["kind"] in lanes.TRAININGS]
    # The first training knows no memory peak yet: it runs alone, with both cores' threads, and records its peak.
    enc = two["encoder-vla-smoke"]
    assert all(_overlap(enc, r) < 0 for r in trainings if r is not enc)
    assert enc["params"]["threads"] == 2 and enc["peak_rss_mb"] > 10
    # Then trainings that fit run two at once (one thread each), and each records its own process's peak.
    pairs = [(a["label"], b["label"]) for i, a in enumerate(trainings) for b in trainings[i + 1:] if _overlap(a, b) > 0.2]
    assert len(pairs) >= 2, pairs
    assert all(r.get("peak_rss_mb") for r in trainings)
    assert all(_overlap(a, b) < 0 for i, a in enumerate(recs["one"].values()) for b in list(recs["one"].values())[i + 1:])
    for label, r in recs["one"].items():
        assert r["key"] == two[label]["key"] and r["result"] == two[label]["result"]
    ev = [sorted((tmp_path / d / "stages" / "eval").glob("*/eval/episodes.jsonl")) for d in ("one", "two")]
    assert [p.read_text() for p in ev[0]] == [p.read_text() for p in ev[1]]
    md = [[ln for ln in (tmp_path / d / "table2.md").read_text().splitlines() if " UTC by " not in ln and "command:" not in ln]
          for d in ("one", "two")]
    assert md[0] == md[1]  # the write-up, less the lines that date it


def test_the_memory_budget_pairs_only_trainings_whose_recorded_peaks_fit():
    class St:
        def __init__(self, kind, group):
            self.kind, self.group, self.params = kind, group, {"threads": 1}

    class Store:
        def done_records(self):
            return [{"kind": "policy", "group": "vla", "peak_rss_mb": 14600.0},
                    {"kind": "policy", "group": "dp", "peak_rss_mb": 3300.0},
                    {"kind": "eval", "group": "x", "peak_rss_mb": 99999.0}]  # the runner's process: not counted

    m = lanes.MemoryBudget(Store(), total_mb=23000.0)  # the 2-core VM: budget 18.4 GB
    vla, dp, tunit = St("policy", "vla"), St("policy", "dp"), St("policy", "vla-tunit")
    assert m.expected(vla) == 14600 and m.expected(dp) == 3300 and m.expected(tunit) == 14600  # unknown: the largest
    assert m.fits(dp, [vla]) and not m.fits(tunit, [vla]) and m.fits(vla, [])
    empty = lanes.MemoryBudget(type("S", (), {"done_records": lambda self: []})(), total_mb=23000.0)
    assert empty.expected(vla) == 11500 and not empty.fits(dp, [vla])  # nothing recorded: half the machine each


def test_the_memory_budget_takes_the_last_recorded_peak_so_a_code_change_shows():
    class St:
        def __init__(self, kind, group):
            self.kind, self.group, self.params = kind, group, {"threads": 1}

    class Store:  # in no order of finishing: seed 1's vla before its prefix cache was built in place, then seed 2's
        def done_records(self):
            return [{"kind": "policy", "group": "vla", "peak_rss_mb": 7200.0, "finished": 300.0},
                    {"kind": "policy", "group": "vla", "peak_rss_mb": 14600.0, "finished": 100.0},
                    {"kind": "policy", "group": "vla-tunit", "peak_rss_mb": 14500.0, "finished": 200.0}]

    m = lanes.MemoryBudget(Store(), total_mb=23000.0)
    vla, tunit = St("policy", "vla"), St("policy", "vla-tunit")
    assert m.expected(vla) == 7200 and m.expected(tunit) == 14500
    assert not m.fits(vla, [tunit]) and not m.fits(vla, [St("policy", "restacvla")])  # unknown: the largest, 14500
    m.learn("policy", "vla-tunit", 7100.0)  # its stage finished again under the new code
    assert m.fits(vla, [tunit]) and m.expected(St("policy", "restacvla")) == 7200


def test_a_stage_process_starts_with_the_trainings_libraries_imported(tmp_path):
    # A training stage process that imported torch and the trainers itself paid 3-4 s before its first step.
    fns = {**fakes.FUNCTIONS, "encoder": fakes.preloaded_checkpoint, "policy": fakes.preloaded_checkpoint}
    _run(tmp_path / "x", 2, fns, "table2")
    trainings = [r for r in StageStore(tmp_path / "x").done_records() if r["kind"] in ("encoder", "policy")]
    assert len(trainings) >= 2 and all(r["result"]["pid"] != os.getpid() for r in trainings)


def test_a_failing_training_stops_the_run_and_keeps_what_finished(tmp_path):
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
    while time.time() < deadline and not pids:  # the encoder, in its own process (alone: no memory peak known yet)
        assert runner_proc.poll() is None, runner_proc.stderr.read().decode()[-2000:]
        for p in (out / "stages").glob("*/.*.partial/running.json") if (out / "stages").exists() else []:
            try:
                pids.add(int(json.loads(p.read_text())["pid"]))
            except (OSError, ValueError, KeyError):
                pass
        time.sleep(0.05)
    assert pids and runner_proc.pid not in pids
    runner_proc.send_signal(signal.SIGKILL)  # the runner alone, as an out-of-memory kill would
    runner_proc.wait()
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids), "a stage process outlived its runner"
    assert runner.status(out)["totals"]["running"] == 0
    res = runner.run("fig-gate", "smoke", out, progress=False, functions=fakes.FUNCTIONS, log=lambda *_: None, cores=2)
    assert res["ran"] == 5 and {r["kind"] for r in StageStore(out).done_records()} >= {"encoder", "tactile-ae", "eval"}
