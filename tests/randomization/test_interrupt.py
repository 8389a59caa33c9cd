"""Ctrl-C during `tacsim generate --workers 2`: exit 130, one line saying what is kept and how to resume,
no traceback from the parent or its workers, no worker left running; the same command then finishes."""

import os
import signal
import subprocess
import sys
import time

from randomization.dataset.validate import validate

# 40 steps: stored, flagged failures. Four one-episode shards on two workers: when the first lands, a second
# round is still to run, so the interrupt finds work in flight even on a loaded machine (with three
# 20-step shards the last two once landed before the test's poll saw the first, and the run finished).
ARGS = ["generate", "--task", "PegTransfer", "--episodes", "4", "--shard-size", "1", "--camera-size", "32",
        "--tactile-scale", "0.25", "--max-steps", "40", "--keep-failures"]


def _cmd(out, workers):
    return [sys.executable, "-m", "tacsim.cli.main", *ARGS, "--workers", str(workers), "--out", str(out)]


def test_ctrl_c_stops_cleanly_and_the_same_command_resumes(tmp_path):
    out = tmp_path / "ds"
    proc = subprocess.Popen(_cmd(out, 2), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # its own process group, as a terminal's foreground job
    manifests = out / "meta" / "manifests"
    deadline = time.monotonic() + 240
    while not (manifests.is_dir() and any(manifests.glob("*.json"))):  # one shard landed, others in flight
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no shard landed in 240 s"
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C does: the whole group, workers included
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    import shlex
    assert err.strip().splitlines()[-1] == ("tacsim generate: interrupted; finished shards are kept; resume with the "
                                            "same command: " + shlex.join(["tacsim", *_cmd(out, 2)[3:]]))
    deadline = time.monotonic() + 30
    while True:  # the workers were stopped, not left simulating
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < deadline, "worker processes still running after the interrupt"
        time.sleep(0.2)
    # One worker resumes what two started (the worker count is not part of the run's identity).
    done = subprocess.run(_cmd(out, 1), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert validate(out) == []
