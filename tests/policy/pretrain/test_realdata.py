"""Plain-folder import of real recordings: round trip into the CMP's frames, and clear refusals."""

import json

import numpy as np
import pytest
from PIL import Image

from policy.pretrain import config as C
from policy.pretrain.data import CMPFrames
from policy.pretrain.realdata import RealDataError, import_plain_folder
from randomization.dataset.lerobot import contract_problems
from randomization.dataset.validate import validate


def _episode(root, name, n=6, gel=(24, 32), cam=(32, 32), state_dim=7, tactile_n=None):
    ep = root / name
    for folder, hw, count in (("wrist", cam, n), ("gelsight", gel, tactile_n or n)):
        (ep / folder).mkdir(parents=True)
        for i in range(count):
            Image.fromarray(np.full((*hw, 3), 100 + i, np.uint8)).save(ep / folder / f"{i:06d}.png")
    np.save(ep / "states.npy", np.cumsum(np.ones((n, state_dim), np.float32), 0))
    (ep / "meta.json").write_text(json.dumps({"task": "insert the plug", "fps": 15}))


def test_import_then_frames(tmp_path):
    src = tmp_path / "real"
    _episode(src, "episode_000")
    _episode(src, "episode_001")
    info = import_plain_folder(src, tmp_path / "ds")
    assert info["total_episodes"] == 2 and info["total_frames"] == 12 and info["fps"] == 15
    assert validate(tmp_path / "ds") == [] and contract_problems(tmp_path / "ds") == []   # loadable in LeRobot too
    f = CMPFrames(tmp_path / "ds", C.cmp_preset("smoke"))
    assert len(f) == 12 and (f.contact == -1).all() and (f.phase == -1).all()
    # previous action = state_t - state_{t-1}: zero at t = 0, then one
    assert np.allclose(f.prev_action[0], 0) and np.allclose(f.prev_action[1], 1)
    b = f.batch([0, 5])
    assert b["tactile"].shape == (2, 3, 32, 40)
    # Issue 33 item 1: importing into an existing dataset exited 0 and rewrote 10 of its files.
    before = {q: q.read_bytes() for q in (tmp_path / "ds").rglob("*") if q.is_file()}
    _episode(src, "episode_002")
    with pytest.raises(ValueError, match=r"holds files this import did not write \(it writes a new dataset\) \(data, "):
        import_plain_folder(src, tmp_path / "ds")
    assert {q: q.read_bytes() for q in (tmp_path / "ds").rglob("*") if q.is_file()} == before


def test_a_missing_source_is_named_as_such(tmp_path, capsys):
    from tacsim.cli.main import main
    assert main(["cmp", "import-real", str(tmp_path / "nope"), "--out", str(tmp_path / "ds")]) == 2
    assert f"{tmp_path / 'nope'}: no such folder" in capsys.readouterr().err and not (tmp_path / "ds").exists()


@pytest.mark.parametrize("kw, match", [
    ({"tactile_n": 5}, "different frame counts"),
    ({"gel": (32, 24)}, "rotate or crop"),
    ({"state_dim": 6}, r"expected \(T, 7\)"),
])
def test_mismatched_streams_are_refused(tmp_path, kw, match):
    src = tmp_path / "real"
    _episode(src, "episode_000", **kw)
    with pytest.raises(RealDataError, match=match):
        import_plain_folder(src, tmp_path / "ds")


def test_missing_gelsight_is_refused(tmp_path):
    src = tmp_path / "real"
    _episode(src, "e0")
    import shutil

    shutil.rmtree(src / "e0" / "gelsight")
    with pytest.raises(RealDataError, match="no gelsight/ folder"):
        import_plain_folder(src, tmp_path / "ds")
