"""DIR/episodes.jsonl: one JSON line per finished episode, appended atomically; resume reads it back.

A record is appended as one whole line with a single write, then flushed and fsync'ed before the
next episode is counted as done, so a kill leaves at most one torn last line (no newline, or not JSON):
`read_records` drops it and truncates the file back to the last whole line, and the episode runs again.

DIR/eval_config.json holds the identity of the command that owns the folder; a different command
is refused by name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from assets.files import write_json_atomic

RECORDS = "episodes.jsonl"
CONFIG = "eval_config.json"


class EvalFolderError(ValueError):
    """--out holds something else than this evaluation."""


def run_lengths(series) -> list:
    """[[value, count], ...]: the series run-length encoded, in order (a record's phases or gripper commands
    change a few times an episode)."""
    out: list = []
    for v in series:
        if out and out[-1][0] == v:
            out[-1][1] += 1
        else:
            out.append([v, 1])
    return out


def append_record(path: Path, record: dict) -> None:
    """Append one record as a single line: one write, flush, fsync."""
    line = (json.dumps(record, sort_keys=True, allow_nan=False) + "\n").encode()
    with open(path, "ab") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def read_records(path: Path, repair: bool = True) -> list[dict]:
    """Every whole record of ``path`` (none if it does not exist).

    A torn last line (a kill mid-write) is dropped and, with ``repair``, cut off the file so the next
    append starts on a fresh line.

    Raises:
        EvalFolderError: a line other than the last is not valid JSON (the file was edited or damaged).
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    # After the last newline: empty for a complete file, a torn record otherwise.
    tail = lines.pop()
    out, good_bytes = [], 0
    for i, line in enumerate(lines):
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1 and not tail:
                tail = line  # a torn line that happened to end in a newline byte: drop it too
                break
            raise EvalFolderError(f"{path}: line {i + 1} is not a JSON record; the file is damaged "
                                  "(remove that line, or use another --out)") from None
        good_bytes += len(line) + 1
    if tail and repair:
        with open(path, "r+b") as f:
            f.truncate(good_bytes)
            f.flush()
            os.fsync(f.fileno())
    return out


def check_folder(out: Path, identity: dict) -> None:
    """Create ``out`` for this evaluation, or check that it already belongs to it.

    Raises:
        EvalFolderError: a non-empty folder that is not an eval folder, or one written by a different
            command (the message names the differing fields).
    """
    from assets.outputs import check_out_dir
    out = Path(out)
    cfg_path = out / CONFIG
    if not cfg_path.is_file():
        # The config is written before any record, so a folder without it is not ours: never write
        # into (or over) what tacsim did not put there (the check every verb's --out makes).
        try:
            check_out_dir(out, writer="tacsim did not write there (it is not a tacsim eval folder)")
        except ValueError as exc:
            raise EvalFolderError(str(exc)) from None
    want = json.loads(json.dumps(identity))  # as stored: tuples become lists
    if cfg_path.exists():
        try:
            stored = json.loads(cfg_path.read_text())
        except json.JSONDecodeError:
            raise EvalFolderError(f"{cfg_path} is damaged (not JSON); use another --out") from None
        if stored != want:
            diff = sorted(k for k in stored.keys() | want.keys() if stored.get(k) != want.get(k))
            raise EvalFolderError(f"{out} holds episodes of a different eval command (differs in {', '.join(diff)}); "
                                  "use another --out, or the same arguments to resume")
        return
    write_json_atomic(cfg_path, want)
