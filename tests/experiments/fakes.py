"""Test doubles of the stage functions: fast, seeded, and resumable the way the real ones are.

They write what the report reads (an eval's episodes.jsonl with `aligned`, `success`, `chunks` and
`phase_per_step`; the primitives' npz) so the runner, the cache and the write-ups are tested without
the simulator. `calls` counts how often each kind really ran. Run as a module, it is a runner with
these doubles installed (for the kill test's child process).
"""

from __future__ import annotations

import json
import os
import sys
import time
import zlib
from pathlib import Path

import numpy as np

from experiments.stages import OUTPUTS
from tasks.outcome import SUCCESS_TEST_VERSION

calls: dict[str, int] = {}
SLEEP_S = float(os.environ.get("TACSIM_TEST_FAKE_SLEEP", "0"))  # per eval episode, so a kill lands mid-stage

# Success probability of each method in the doubles, so tables have a clear ordering to test against.
RATES = {"restacvla": 0.9, "vla": 0.1, "expert": 1.0}


def _count(kind: str) -> None:
    calls[kind] = calls.get(kind, 0) + 1


def fake_corpus(st, work, deps):
    _count(st.kind)
    (work / OUTPUTS[st.kind]).mkdir(exist_ok=True)
    n = st.inputs["episodes_per_task"]
    per = {t: {"drawn": n, "stored": n, "expert_failures": 0} for t in st.inputs["tasks"]}
    return {"episodes": n * len(per), "frames": 50 * n * len(per), "failed": 0, "per_task": per}


def fake_checkpoint(st, work, deps):
    _count(st.kind)
    for role, path in deps.items():
        assert Path(path).exists(), f"{st.kind} got a missing {role} at {path}"
    (work / OUTPUTS[st.kind]).write_text(json.dumps({"kind": st.kind, "inputs": st.inputs}))
    return {"loss": 0.5}


def fake_eval(st, work, deps):
    _count(st.kind)
    if st.inputs.get("policy") == "expert":  # the reference row: no policy stage
        assert "policy" not in deps
        method = "expert"
    else:
        assert Path(deps["policy"]).is_file()
        method = json.loads(Path(deps["policy"]).read_text())["inputs"]["method"]
    out = work / OUTPUTS[st.kind]
    out.mkdir(exist_ok=True)
    path = out / "episodes.jsonl"
    done = len(path.read_text().splitlines()) if path.exists() else 0  # resume as the real evaluator does
    i = st.inputs
    rng = np.random.default_rng([i["seed"], zlib.crc32(i["task"].encode()), zlib.crc32(method.encode())])
    p = RATES.get(method, 0.5)
    outcomes = rng.random((i["episodes"], 2))
    for e in range(done, i["episodes"]):
        success = bool(outcomes[e, 0] < p)
        phases = ["approach"] * 4 + ["pre-contact"] * 3 + ["alignment"] * 3 + ["interaction"] * 4 + ["success"]
        chunks = [{"step": t, "gate": (0.05 if t < 7 else 0.8) if method.startswith("restacvla") else None}
                  for t in range(0, 14, 2)]
        # The per-step series a real record holds beside the phases (experiments.thinning summarises them).
        lateral = [round(float(x), 4) for x in np.linspace(8.0, 0.3 + outcomes[e, 1], 15)]
        gel = [0.0] * 5 + [round(float(x), 4) for x in rng.uniform(1.0, 9.0, 9)] + [0.0 if e % 2 else 3.0]
        ft = [0.0] * 7 + [round(float(x), 4) for x in rng.uniform(0.5, 12.0, 8)]
        rec = {"task": i["task"], "episode": e, "success": success, "aligned": success or bool(outcomes[e, 1] < p),
               "phase_per_step": phases, "chunks": chunks, "steps": 14, "failure": None if success else "timeout",
               "success_test": SUCCESS_TEST_VERSION, "lateral_error_mm_per_step": lateral,
               "gel_force_per_step": gel, "ft_force_per_step": ft, "wall_s": 1.0,
               "phases_reached": {"approach": 0, "pre-contact": 4, "alignment": 7, "interaction": 10}}
        with open(path, "a") as f:
            f.write(json.dumps(rec) + "\n")
        time.sleep(SLEEP_S)  # after the record: a kill test sees a partial stage with episodes in it
    return {"episodes": i["episodes"]}


def fake_primitives(st, work, deps):
    _count(st.kind)
    n = st.inputs["points"]
    rng = np.random.default_rng(0)
    task = rng.integers(0, len(st.inputs["tasks"]), n)
    contact = rng.integers(0, 2, n)
    # Contact frames sit in task clusters, free-space frames in one shared blob (the paper's picture).
    h = rng.normal(0, 0.1, (n, 4)) + np.where(contact[:, None] == 1, np.eye(4)[task % 4] * 3, 0)
    np.savez(work / OUTPUTS[st.kind], embedding=h[:, :2], h=h, task=task, contact=contact,
             phase=np.where(contact == 1, 3, 0), code=rng.integers(0, 4, n), sigma=rng.random(n),
             episode=np.zeros(n, int), frame=np.arange(n))
    return {"contact_source": "contact.environment", "codes_used_contact": 4, "codes_used_free": 1}


def slow_checkpoint(st, work, deps):
    """fake_checkpoint after half a second (TACSIM_TEST_TRAIN_SLEEP: as long as it says): long enough for two
    stages run side by side to overlap."""
    time.sleep(float(os.environ.get("TACSIM_TEST_TRAIN_SLEEP", "0.5")))
    return fake_checkpoint(st, work, deps)


def preloaded_checkpoint(st, work, deps):
    """fake_checkpoint that records its process and refuses to run where the trainings' libraries are not imported
    yet (a stage process forks from a server that imported them: experiments.steps.STAGE_PROCESS_IMPORTS)."""
    import sys

    from experiments.steps import STAGE_PROCESS_IMPORTS

    missing = [m for m in STAGE_PROCESS_IMPORTS if m not in sys.modules]
    if missing:
        raise RuntimeError(f"not imported before the stage began: {missing}")
    return {**fake_checkpoint(st, work, deps), "pid": os.getpid()}


def broken_checkpoint(st, work, deps):
    """A training that fails after a moment (module level: a stage process can pickle it)."""
    time.sleep(0.2)
    raise RuntimeError(f"{st.kind} went wrong on purpose")


FUNCTIONS = {"demos": fake_corpus, "cmp-corpus": fake_corpus, "tactile-ae": fake_checkpoint, "cmp": fake_checkpoint,
             "encoder": fake_checkpoint,
             "policy": fake_checkpoint, "eval": fake_eval, "primitives": fake_primitives}


if __name__ == "__main__":  # python -m tests.experiments.fakes NAME PRESET OUT [SEEDS [CORES]]
    from experiments.runner import run

    name, preset, out = sys.argv[1:4]
    cores = int(sys.argv[5]) if len(sys.argv) > 5 else 1
    # With two cores the trainings are the slow doubles, so a kill lands while stage processes run.
    fns = FUNCTIONS if cores == 1 else {**FUNCTIONS, "encoder": slow_checkpoint, "tactile-ae": slow_checkpoint}
    run(name, preset, out, seeds=int(sys.argv[4]) if len(sys.argv) > 4 else None, progress=False, functions=fns,
        cores=cores)
