"""Atomic records, the torn-line repair, and the folder identity check."""

import json

import pytest

from policy.eval.records import EvalFolderError, append_record, check_folder, read_records


def test_append_and_read_back(tmp_path):
    p = tmp_path / "episodes.jsonl"
    recs = [{"task": "t", "episode": i, "x": [1.5, None]} for i in range(3)]
    for r in recs:
        append_record(p, r)
    assert read_records(p) == recs


def test_torn_last_line_is_dropped_and_cut_off(tmp_path):
    p = tmp_path / "episodes.jsonl"
    append_record(p, {"episode": 0})
    whole = p.read_bytes()
    with open(p, "ab") as f:
        f.write(b'{"episode": 1, "trunc')  # a kill mid-write
    assert read_records(p) == [{"episode": 0}]
    assert p.read_bytes() == whole
    append_record(p, {"episode": 1})
    assert read_records(p) == [{"episode": 0}, {"episode": 1}]


def test_damaged_middle_line_is_an_error(tmp_path):
    p = tmp_path / "episodes.jsonl"
    p.write_bytes(b'{"episode": 0}\nnot json\n{"episode": 2}\n')
    with pytest.raises(EvalFolderError, match="line 2 is not a JSON record"):
        read_records(p)


def test_folder_identity(tmp_path):
    ident = {"seed": 1000, "tasks": ["a"], "episodes": 3}
    out = tmp_path / "ev"
    check_folder(out, ident)
    assert json.loads((out / "eval_config.json").read_text()) == ident
    check_folder(out, dict(ident))  # same command: fine
    with pytest.raises(EvalFolderError, match=r"different eval command \(differs in episodes, seed\)"):
        check_folder(out, {**ident, "seed": 7, "episodes": 4})


def test_foreign_folder_is_refused_and_untouched(tmp_path):
    (tmp_path / "mine.txt").write_text("keep")
    with pytest.raises(EvalFolderError, match=r"it is not a tacsim eval folder\) \(mine.txt\)"):
        check_folder(tmp_path, {"seed": 1})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt"]
    check_folder(tmp_path / "empty_ok", {"seed": 1})
