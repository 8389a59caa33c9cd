"""Bad input to the CMP tools gets a one-line error naming the fix, never a traceback, and nothing is
created on the way (issue 16): damaged checkpoints, episodes a dataset does not hold."""

import subprocess
import sys

import pytest
import torch

from policy.common.checkpoint import CheckpointError, load_checkpoint


def _bad(tmp_path, kind):
    p = tmp_path / f"{kind}.pt"
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "garbage":
        p.write_bytes(b"this is not a checkpoint at all" * 10)
    elif kind == "truncated":
        buf = tmp_path / "full.pt"
        torch.save({"format": "tacsim-policy-ckpt-1", "kind": "cmp", "w": torch.zeros(1000)}, buf)
        p.write_bytes(buf.read_bytes()[:300])
    return p


@pytest.mark.parametrize("kind", ["empty", "garbage", "truncated"])
def test_load_checkpoint_names_the_file_and_the_fix(tmp_path, kind):
    with pytest.raises(CheckpointError, match=rf"{kind}\.pt cannot be read as a checkpoint .*retrain it, or pass"):
        load_checkpoint(_bad(tmp_path, kind))


@pytest.mark.parametrize("argv", [
    ["cmp", "inspect", "{ckpt}", "--data", "{tmp}/nodata", "--out", "{tmp}/inspect"],
    ["train", "cmp", "--init", "{ckpt}", "--data", "{tmp}/nodata", "--out", "{tmp}/ft.pt"],
    ["train", "cmp", "--tactile-ae", "{ckpt}", "--data", "{tmp}/nodata", "--out", "{tmp}/c.pt"],
])
def test_cli_prints_one_line_and_creates_nothing(tmp_path, argv):
    ckpt = _bad(tmp_path, "truncated")
    args = [a.format(ckpt=ckpt, tmp=tmp_path) for a in argv]
    r = subprocess.run([sys.executable, "-m", "tacsim.cli.main", *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "cannot be read as a checkpoint" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full.pt", "truncated.pt"]


def test_episodes_outside_the_dataset_are_named_with_what_it_holds(corpus):
    from policy.pretrain import config as C
    from policy.pretrain.data import CMPFrames, StreamMismatchError
    with pytest.raises(StreamMismatchError, match=r"has no episode\(s\) 50-52, 60; it holds 6 episode\(s\), 0-5"):
        CMPFrames(corpus, C.cmp_preset("smoke"), episodes=[0, 50, 51, 52, 60])


def test_a_training_with_its_progress_bar_prints_no_warning(corpus, tmp_path):
    """Every training used to print torch's 'Converting a tensor with requires_grad=True to a scalar'
    UserWarning (the progress bar read the live loss), breaking the bar (issue 16)."""
    r = subprocess.run([sys.executable, "-W", "always", "-m", "tacsim.cli.main", "train", "tactile-ae", "--data",
                        str(corpus), "--out", str(tmp_path / "ae.pt"), "--preset", "smoke", "--steps", "2"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "Warning" not in r.stderr, r.stderr


def test_inspect_refuses_a_folder_with_files_it_did_not_write(tmp_path):
    from policy.pretrain.inspect_cmp import inspect_cmp
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match=r"holds files cmp inspect did not write \(notes.txt\)"):
        inspect_cmp(tmp_path / "none.pt", tmp_path, out)
    assert (out / "notes.txt").read_text() == "keep me"


def test_training_never_overwrites_a_file_it_did_not_write_even_with_fresh(corpus, tmp_path):
    from policy.pretrain import config as C
    from policy.pretrain.trainer import train_tactile_ae
    out = tmp_path / "notes.pt"
    out.write_text("someone's file")
    for fresh in (False, True):
        with pytest.raises(CheckpointError, match="is not a tacsim checkpoint .*choose another --out"):
            train_tactile_ae(corpus, out, C.tactile_preset("smoke"), C.replace(C.train_preset("smoke"), steps=1),
                             fresh=fresh, progress=False)
    assert out.read_text() == "someone's file"


@pytest.mark.parametrize("verb", [["tactile-ae"], ["cmp"], ["policy", "--method", "vla"]])
def test_zero_steps_is_refused_in_one_line(tmp_path, capsys, verb):
    from tacsim.cli.main import main
    assert main(["train", *verb, "--data", str(tmp_path), "--out", str(tmp_path / "x.pt"), "--steps", "0"]) == 2
    err = capsys.readouterr().err
    assert "--steps must be at least 1" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.pt").exists()


def test_behaviour_cloning_leaves_out_failed_episodes_stored_flagged(tmp_path, monkeypatch):
    """A --keep-failures corpus holds failed expert episodes flagged: they are not demonstrations."""
    from policy.family import config as PC
    from policy.family.data import PolicyData
    from policy.pretrain.data import StreamMismatchError
    from randomization.dataset.reader import DatasetReader
    from randomization.factory import GenerateConfig, generate
    from tests.randomization.fake_factory import fake_shards

    def corpus(name, fails):
        fake_shards(monkeypatch, {"tacsim/PegInHole-v0": fails}, [], views=("wrist",))
        generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=3, out=str(tmp_path / name),
                                keep_failures=True), progress=False)
        return tmp_path / name

    base = PC.method_config("vla", "smoke")
    cfg = PC.replace(base, obs=PC.replace(base.obs, views=("wrist",)))
    out = corpus("some", {1})
    data = PolicyData(out, cfg)
    r = DatasetReader(out)
    failed = [e for e in r.episodes if not r.episode_meta(e)["success"]]
    assert len(failed) == 1 and data.skipped_failures == failed
    assert failed[0] not in data.episode_list and len(data.episode_list) == 2
    with pytest.raises(StreamMismatchError, match="all 3 are failed expert episodes"):
        PolicyData(corpus("all", {0, 1, 2}), cfg)
