"""scripts/check_lerobot.sh tries each Python it finds and moves on (issue 33 item 9): a pyenv shim on PATH
for a version that is not installed is skipped, and pyenv's installed versions are candidates too."""

import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "check_lerobot.sh"


def _exe(path: Path, body: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(0o755)
    return path


def _print_python(tmp_path: Path) -> str:
    for name in ("python3.12", "python3.13", "python3.14", "python3"):  # hide the machine's own Pythons
        if not (tmp_path / "bin" / name).exists():
            _exe(tmp_path / "bin" / name, "exit 1")
    env = {"PATH": f"{tmp_path / 'bin'}:/usr/bin:/bin", "PYENV_ROOT": str(tmp_path / "pyenv"), "HOME": str(tmp_path)}
    return subprocess.run(["bash", str(SCRIPT), "--print-python"], env=env, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_a_shim_that_does_not_run_is_skipped_for_an_installed_pyenv_version(tmp_path):
    _exe(tmp_path / "bin" / "python3.12", "echo \"pyenv: python3.12: command not found\" >&2; exit 127")
    _exe(tmp_path / "pyenv" / "versions" / "3.9.18" / "bin" / "python3", "exit 1")  # runs, too old
    good = _exe(tmp_path / "pyenv" / "versions" / "3.12.1" / "bin" / "python3", "exit 0")
    assert _print_python(tmp_path) == str(good)  # was the shim, then "python3.12 is older than 3.12"


def test_with_no_candidate_it_would_build_one(tmp_path):
    _exe(tmp_path / "bin" / "python3.12", "exit 127")
    assert _print_python(tmp_path).startswith("none (would build ")
