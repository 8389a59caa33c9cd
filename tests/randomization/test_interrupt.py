"""Ctrl-C during `tacsim generate --workers 2`: exit 130, one line saying what is kept and how to resume,
no traceback from the parent or its workers, no worker left running; the same command then finishes."""

import os
import signal
import subprocess
import sys
import time

from randomization.dataset.validate import validate

ARGS = ["generate", "--task", "PegTransfer", "--episodes", "3", "--shard-size", "1", "--camera-size", "32",
        "--tactile-scale", "0.25", "--max-steps", "20", "--keep-failures"]  # 20 steps: stored, flagged failures


def _cmd(out, workers):
    return [sys.executable, "-m", "tacsim.cli.main", *ARGS, "--workers", str(workers), "--out", str(out)]


def test_ctrl_c_stops_cleanly_and_the_same_command_resumes(tmp_path):
    out = tmp_path / "ds"
    # Its own process group, as a terminal's foreground job, and with Ctrl-C's default action, as a shell
    # gives a foreground job: a test session started in the background (`nohup pytest ... &`) ignores
    # SIGINT, and an ignored signal is inherited, so the run would finish instead of being interrupted.
    proc = subprocess.Popen(_cmd(out, 2), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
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
