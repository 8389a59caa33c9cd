"""`tacsim dataset view`: writes an MP4 or a PNG contact sheet and never replaces a file tacsim did not write
(issue 33 item 1)."""

import pytest

from randomization.factory import GenerateConfig, generate
from tacsim.cli.main import main
from assets.outputs import is_tacsim_file
from tests.randomization.fake_factory import fake_shards


@pytest.fixture()
def dataset(tmp_path, monkeypatch):
    fake_shards(monkeypatch, {}, [], views=("wrist",))
    root = tmp_path / "ds"
    generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(root)), progress=False)
    return root


@pytest.mark.parametrize("name", ["existing.png", "existing.mp4"])
def test_an_existing_file_is_refused_and_left_as_it_was(dataset, tmp_path, capsys, name):
    out = tmp_path / name
    out.write_bytes(b"the user's own file")
    assert main(["dataset", "view", str(dataset), "--episode", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists and tacsim did not write it" in err[0]
    assert out.read_bytes() == b"the user's own file"


@pytest.mark.parametrize("name", ["v.png", "v.mp4"])
def test_a_rerun_replaces_its_own_file(dataset, tmp_path, name):
    out = tmp_path / name
    for _ in range(2):
        assert main(["dataset", "view", str(dataset), "--episode", "0", "--out", str(out)]) == 0
        assert is_tacsim_file(out)
