"""The stage cache: each stage of an experiment is a folder named by a hash of its inputs.

A `Stage` is a kind (demos, tactile-ae, policy, eval, ...), the plain-data inputs that determine
its output, and the stages it reads (`deps`, by role). Its key is the SHA-256 of (kind, the kind's
code version, inputs, the deps' keys): change any input, or anything upstream, and it is a new
stage in a new folder; nothing is silently reused.

`StageStore.execute` runs a stage in `stages/<kind>/.<label>-<key>.partial/`, writes `stage.json`
(inputs, result, wall time, machine) there and renames the folder to `stages/<kind>/<label>-<key>/`:
a folder without the `.partial` suffix is a finished stage, whatever happened before. A kill leaves
the partial folder; the next run calls the stage function on it again, and the functions resume
from what is there (the factory skips finished shards, the trainers continue from their checkpoint).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import socket
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Callable

from assets.files import fsync_dir, write_json_atomic

# Bumped when a kind's stage function changes what it writes for the same inputs, so that stored
# results of the old code are not mistaken for the new one's.
# demos / cmp-corpus 2: the default sensor renders the calibrated GelSight Mini optics (issue 17), and
# datasets record their sensor model. 3: PyBullet's gel compliance follows the sensor's foundation model
# (the experts' physics changed; the sensor model id changed with it). 4: that feedback became the
# default again, now that it holds a grasp steady (issue 17; between 3 and 4 the default was the penalty).
# demos / cmp-corpus 5, eval 2: issue 29's success test (tasks.outcome.SUCCESS_TEST_VERSION 2: a part let go
# that fell into place is dropped_part; PegTransfer's red target post and its expert's slower, held lift).
# demos / cmp-corpus 6: every frame records observation.controller_target (issue 30). 7: camera video is
# stored lossless (libx264rgb crf 0), so policies and the CMP train on the pixels evaluation renders (issue 30).
# policy 2, eval 3: policies predict controller targets and a gripper bit, with per-task stats (issue 30).
# encoder 1: the shared end-to-end `vla` whose observation side the methods freeze (issue 30).
# demos / cmp-corpus 8: the sensor renders through the fused fast optics (issue 32; its touch images differ
# from the numpy reference's by 1 DN on under 0.1 % of their values). 9: corpora store the touch record
# (record/, what the optics were given per frame: issue 32, requirement 1). 10: corpora store the pose record
# (record/poses: issue 32, requirement 1) and the insertion experts push home with a bounded force (issue 30).
# cmp 2, primitives 2: the CMP records its held-out episodes, and the primitives figure and sigma's contact/free
# ratio are measured on them (issue 31, requirement 1).
STAGE_VERSIONS = {"demos": 10, "cmp-corpus": 10, "tactile-ae": 1, "cmp": 2, "encoder": 1, "policy": 2, "eval": 3,
                  "primitives": 2}
# The file or folder each kind leaves in its stage folder.
OUTPUTS = {"demos": "data", "cmp-corpus": "data", "tactile-ae": "tactile_ae.pt", "cmp": "cmp.pt", "encoder": "policy.pt",
           "policy": "policy.pt", "eval": "eval", "primitives": "primitives.npz"}
RECORD = "stage.json"
RUNNING = "running.json"


class StageError(RuntimeError):
    """A stage failed; its partial folder is kept so the same command resumes it."""


def canonical(obj) -> str:
    """JSON with sorted keys and no whitespace: equal inputs give equal text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Stage:
    """One cached unit of work.

    Attributes:
        kind: one of STAGE_VERSIONS.
        label: a readable name for folders and progress lines (not part of the key).
        inputs: plain JSON data that determines the output (with the deps).
        deps: (role, Stage) pairs this stage reads.
        units: the size of its work in the kind's unit (episodes, steps), for time estimates.
        group: what the kind's time per unit depends on (the method, the task), for estimates.
        params: how to run it that does not change its output (worker counts): not part of the key, so a
            stage started with 2 workers may be finished with 1 (the factory and the evaluator allow it).
        version: the kind's code version its key uses; None = this code's (STAGE_VERSIONS). A folder
            made by an older tacsim is read back with the versions it recorded.
    """

    kind: str
    label: str
    inputs: dict
    deps: tuple = ()
    units: float = 1.0
    group: str = ""
    params: dict = field(default_factory=dict)
    version: int | None = None

    def __post_init__(self):
        if self.kind not in STAGE_VERSIONS:
            raise ValueError(f"unknown stage kind {self.kind!r}")
        canonical(self.inputs)  # fails now, not later, on inputs JSON cannot hold

    @cached_property
    def key(self) -> str:
        text = canonical({"kind": self.kind, "version": self.code_version, "inputs": self.inputs,
                          "deps": {role: dep.key for role, dep in self.deps}})
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def code_version(self) -> int:
        return STAGE_VERSIONS[self.kind] if self.version is None else self.version

    @property
    def name(self) -> str:
        return f"{self.label}-{self.key}"

    def dep(self, role: str) -> "Stage":
        for r, d in self.deps:
            if r == role:
                return d
        raise KeyError(role)


def speed_probe() -> dict:
    """How fast this machine runs a fixed single-threaded workload now, and how busy it is: {"probe_s": seconds
    for ~1.5 M pure-Python multiply-adds (about 0.1 s on an idle core of the 2-core VM), "load_1min": the
    1-minute load average}. A stage records it as it starts, so stage times from different hours (a VM's own
    speed drifts: the same policy training ran 1.1-1.4x slower within one session on 2026-12-24, and the test
    suite 1.6x slower than two sessions before) or with other work beside them can be told apart."""
    t0 = time.perf_counter()
    acc = 0
    for i in range(1_500_000):
        acc += i * i
    return {"probe_s": round(time.perf_counter() - t0, 4), "load_1min": round(os.getloadavg()[0], 2)}


def machine() -> dict:
    """Where a stage ran: host, CPU model and count, GPU (if torch sees one)."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = None
    try:
        import torch

        if torch.cuda.is_available():
            gpu = torch.cuda.get_device_name(0)
    except Exception:
        pass
    return {"host": socket.gethostname(), "cpu": cpu, "cpus": os.cpu_count(), "gpu": gpu,
            "python": platform.python_version(), "platform": platform.platform()}


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


StageFn = Callable[[Stage, Path, dict], dict]


@dataclass
class StageStore:
    """The stages under `root/stages`."""

    root: Path
    _machine: dict = field(default_factory=dict, repr=False)
    # Called when a stage ends, before its record is written: more fields for the record (experiments.lanes: a
    # stage process's peak memory).
    _extra: Callable[[], dict] | None = field(default=None, repr=False)

    def __post_init__(self):
        self.root = Path(self.root)

    def final(self, st: Stage) -> Path:
        return self.root / "stages" / st.kind / st.name

    def partial(self, st: Stage) -> Path:
        return self.root / "stages" / st.kind / f".{st.name}.partial"

    def output(self, st: Stage) -> Path:
        """The stage's product (a done stage's), e.g. stages/policy/restacvla-s0-<key>/policy.pt."""
        return self.final(st) / OUTPUTS[st.kind]

    def is_done(self, st: Stage) -> bool:
        return (self.final(st) / RECORD).is_file()

    def record(self, st: Stage) -> dict | None:
        p = self.final(st) / RECORD
        return json.loads(p.read_text()) if p.is_file() else None

    def running(self, st: Stage) -> dict | None:
        """The running.json of a partial stage whose process is alive on this host, else None."""
        p = self.partial(st) / RUNNING
        if not p.is_file():
            return None
        try:
            r = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            return None
        if r.get("host") == socket.gethostname() and _pid_alive(int(r.get("pid", -1))):
            return r
        return None

    def execute(self, st: Stage, fn: StageFn) -> dict:
        """Run `fn(stage, workdir, deps)` unless the stage is done; returns its record.

        deps maps each role to the dependency's output path. Raises StageError (partial kept) if fn fails.
        """
        if self.is_done(st):
            return self.record(st)
        missing = [role for role, d in st.deps if not self.is_done(d)]
        if missing:
            raise StageError(f"stage {st.kind}/{st.name} needs {', '.join(missing)} first (not done)")
        work = self.partial(st)
        resumed = work.exists()
        work.mkdir(parents=True, exist_ok=True)
        prior = self._earlier_seconds(work)
        speed = speed_probe()  # before the stage's own work: the machine as the stage found it
        started = time.time()
        write_json_atomic(work / RUNNING, {"pid": os.getpid(), "host": socket.gethostname(), "started": started})
        attempts = work / "attempts.json"
        t0 = time.perf_counter()
        try:
            result = fn(st, work, {role: self.output(d) for role, d in st.deps})
        except BaseException as exc:
            write_json_atomic(attempts, {"seconds": prior + time.perf_counter() - t0})
            (work / RUNNING).unlink(missing_ok=True)
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            import traceback

            (work / "error.log").write_text("".join(traceback.format_exception(exc)))
            first = (str(exc).strip().splitlines() or [""])[0][:300]
            raise StageError(f"stage {st.kind}/{st.name} failed: {type(exc).__name__}: {first} (traceback in "
                             f"{work / 'error.log'}; the work so far is kept there: rerun the same command to "
                             "resume)") from exc
        seconds = time.perf_counter() - t0
        if not self._machine:
            self._machine = machine()
        rec = {"kind": st.kind, "key": st.key, "label": st.label, "version": st.code_version,
               "inputs": st.inputs, "params": st.params, "deps": {role: f"{d.kind}/{d.name}" for role, d in st.deps},
               "units": st.units, "group": st.group, "result": result or {},
               "seconds": seconds, "seconds_earlier_attempts": prior, "resumed": resumed,
               "started": started, "finished": time.time(), "machine": self._machine, "speed_at_start": speed,
               "load_1min_at_end": round(os.getloadavg()[0], 2)} | (self._extra() if self._extra else {})
        (work / RUNNING).unlink(missing_ok=True)
        attempts.unlink(missing_ok=True)
        (work / "error.log").unlink(missing_ok=True)
        write_json_atomic(work / RECORD, rec)
        os.rename(work, self.final(st))  # the commit point
        fsync_dir(work.parent)
        return rec

    @staticmethod
    def _earlier_seconds(work: Path) -> float:
        """Wall time spent in this partial folder by earlier attempts: failed ones recorded it in
        attempts.json; a killed one left its running.json, and its last write to the folder dates its end."""
        attempts = work / "attempts.json"
        prior = float(json.loads(attempts.read_text()).get("seconds", 0.0)) if attempts.is_file() else 0.0
        stale = work / RUNNING
        if stale.is_file():
            try:
                began = float(json.loads(stale.read_text())["started"])
                last = max([p.stat().st_mtime for p in work.rglob("*")
                            if p.is_file() and p.name not in (RUNNING, "attempts.json")], default=began)
                prior += max(0.0, last - began)
            except (OSError, ValueError, KeyError, json.JSONDecodeError):
                pass
            write_json_atomic(attempts, {"seconds": prior})
        return prior

    def done_records(self) -> list[dict]:
        """Every finished stage's record in this store (any experiment, any preset)."""
        out = []
        for p in sorted((self.root / "stages").glob(f"*/*/{RECORD}")):
            if not p.parent.name.startswith("."):
                out.append(json.loads(p.read_text()))
        return out


def episode_records(store: StageStore, st: Stage) -> list[dict] | None:
    """The evaluation's per-episode records (episodes.jsonl), or None if the stage is not done."""
    if not store.is_done(st):
        return None
    path = store.output(st) / "episodes.jsonl"
    out = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if line:
            out.append(json.loads(line))
    return out
