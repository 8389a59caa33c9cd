"""What `tacsim generate` refuses, and that a refused or failed command leaves nothing behind (issue 33,
items 3 and 4). Simulation-free: the factory's shards are faked (tests/randomization/fake_factory.py)."""

import pytest

import randomization.factory as factory
from randomization.dataset.reader import DatasetReader
from randomization.dataset.validate import validate
from randomization.factory import GenerateConfig, generate
from randomization.output_folder import claim_out_dir
from tacsim.cli.main import main
from tests.randomization.fake_factory import fake_shards

ARGS = ["generate", "--episodes", "1", "--camera-size", "32", "--tactile-scale", "0.25"]


def test_a_task_named_twice_is_kept_once_with_a_note(tmp_path, monkeypatch, capsys):
    fake_shards(monkeypatch, {}, [])
    out = tmp_path / "g"
    assert main([*ARGS, "--task", "PegInHole,tacsim/PegInHole-v0", "--out", str(out)]) == 0
    assert "tacsim/PegInHole-v0 more than once; each task is kept once" in capsys.readouterr().err
    assert validate(out) == [] and len(DatasetReader(out).episodes) == 1  # was two byte-identical episodes
    with pytest.raises(ValueError, match="names tacsim/PegInHole-v0 twice"):
        GenerateConfig(tasks=("tacsim/PegInHole-v0",) * 2, episodes=1, out=str(tmp_path / "x"))


@pytest.mark.parametrize("twice, message", [
    (["--task", "PegInHole", "--task", "PlateWiping"], "--task given twice ('PegInHole', then 'PlateWiping')"),
    (["--task", "PegInHole", "--seed", "1", "--seed", "2"], "--seed given twice"),
    (["--task", "PegInHole", "--perturb", "grasp,grasp"], "perturbation 'grasp' is named twice"),
])
def test_an_option_or_group_given_twice_is_refused(tmp_path, capsys, twice, message):
    argv = [*ARGS, *twice, "--out", str(tmp_path / "g")]
    if "given twice" in message:  # argparse's own refusal: usage and the error, exit 2
        with pytest.raises(SystemExit, match="2"):
            main(argv)
    else:
        assert main(argv) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "g").exists()


def test_a_refused_command_leaves_nothing_and_the_corrected_one_runs(tmp_path, monkeypatch, capsys):
    out = tmp_path / "g"
    assert main([*ARGS[:-1], "0", "--task", "PegInHole", "--out", str(out)]) == 2
    assert "--tactile-scale must be in [0.05, 1], got 0.0" in capsys.readouterr().err
    assert not out.exists()  # was: meta/tacsim-generate.json, and the corrected command refused
    fake_shards(monkeypatch, {}, [])
    assert main([*ARGS, "--task", "PegInHole", "--out", str(out)]) == 0 and validate(out) == []


@pytest.mark.parametrize("error", [RuntimeError("the renderer failed"), KeyboardInterrupt()])
def test_a_run_stopped_before_its_first_shard_takes_back_what_it_wrote(tmp_path, monkeypatch, error):
    def run_shard(cfg_dict, plan_dict):
        (factory.Path(cfg_dict["out"]) / "data").mkdir(parents=True, exist_ok=True)  # a partial shard's folder
        raise error
    monkeypatch.setattr(factory, "run_shard", run_shard)
    new = tmp_path / "new" / "g"
    empty = tmp_path / "empty"
    empty.mkdir()
    for out in (new, empty):
        with pytest.raises(type(error)):
            generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(out)), progress=False)
    assert not (tmp_path / "new").exists() and list(empty.iterdir()) == []


def test_a_folder_started_by_another_command_says_no_shard_finished(tmp_path, monkeypatch):
    out = tmp_path / "g"
    claim_out_dir(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(out), seed=1))
    with pytest.raises(ValueError, match=r"was started by \(no shard finished: a run killed early\) a different "
                                         r"generate command \(differs in seed\)"):
        generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(out)), progress=False)


def test_a_folder_of_shards_from_before_issue_30_is_not_resumed(tmp_path, monkeypatch):
    # Same command, same versions, older code: kept, its shards would lack observation.controller_target
    # beside new ones that record it.
    cfg = GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(tmp_path / "g"), shard_size=1)
    fake_shards(monkeypatch, {}, [], before_issue_30=True)
    generate(cfg, progress=False)
    fake_shards(monkeypatch, {}, [])
    with pytest.raises(ValueError, match=r"holds shards made before observation.controller_target was recorded "
                                         r"\(issue 30\); use another --out"):
        generate(cfg, progress=False)


def test_a_folder_of_shards_with_lossy_camera_video_is_not_resumed(tmp_path, monkeypatch):
    # Same command and versions, older code: its lossy camera shards would sit beside lossless ones.
    cfg = GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=2, out=str(tmp_path / "g"), shard_size=1)
    fake_shards(monkeypatch, {}, [], views=("wrist",), lossy_cameras=True)
    generate(cfg, progress=False)
    fake_shards(monkeypatch, {}, [], views=("wrist",))
    with pytest.raises(ValueError, match=r"holds shards whose camera video is lossy H.264 \(made before issue 30\); "
                                         r"use another --out"):
        generate(cfg, progress=False)
