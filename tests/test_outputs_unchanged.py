"""Behaviour unchanged (issue 34 requirement 6): `tacsim generate`, `tacsim eval` and `tacsim press`,
one tiny seed each, write what the tree before the house refactors (commit 3bd8726) wrote.

Each test runs its command as a subprocess and compares per-stream sha256 fingerprints of the
canonicalised content (parquet columns, decoded video frames, eval records without wall-clock and
path fields, press images and arrays; tests/outputs_fingerprint.py says what is left out and why)
with tests/data/outputs_unchanged.json, and names every stream that differs.

The fingerprints are platform-dependent: PyBullet's and the numba optics' floats and SAPIEN's pixels
(here lavapipe, "llvmpipe (LLVM 15.0.6, 256 bits)") may differ on another CPU, render device or
package build. The JSON records the platform they were computed on; on a different one the tests
skip, saying what differs. To compute them again, from a tree you trust (3bd8726 for requirement 6):

    git worktree add /tmp/before 3bd8726
    .venv/bin/python -m tests.outputs_fingerprint --regenerate --tree /tmp/before
    git worktree remove --force /tmp/before

Rendering is bit-stable run to run on this machine (the x264 lossless videos decode to the same
frames), so the camera frames are fingerprinted too. ~35 s for the three on the 2-core machine.
"""

import json

import pytest

from tests.outputs_fingerprint import COMMANDS, ROOT, STORED, current_platform, diff, run_command

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def stored():
    data = json.loads(STORED.read_text())
    assert data["commands"] == COMMANDS, (f"COMMANDS changed since {STORED.name} was written: regenerate it "
                                          "(tests/outputs_fingerprint.py says how)")
    here, then = current_platform(), data["recorded_on"]["platform"]
    if here != then:
        keys = sorted(k for k in set(here) | set(then) if here.get(k) != then.get(k))
        what = "; ".join(f"{k}: {then.get(k)} there, {here.get(k)} here" for k in keys)
        pytest.skip(f"fingerprints recorded on another platform ({what}); regenerate them "
                    "(tests/outputs_fingerprint.py says how)")
    return data


@pytest.mark.parametrize("command", [pytest.param("generate", marks=pytest.mark.render), "eval", "press"])
def test_outputs_equal_the_stored_fingerprints(stored, command, tmp_path):
    found = run_command(command, ROOT, tmp_path / command, timeout=300)
    differs = diff(stored["fingerprints"][command], found)
    assert not differs, (f"tacsim {command} now writes something else than commit "
                         f"{stored['recorded_on']['commit'][:7]} did, in: {', '.join(differs)}")
