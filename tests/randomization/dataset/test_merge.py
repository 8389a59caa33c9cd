"""`tacsim dataset merge`: a renumbered, valid union of its sources that reports what they were drawn with,
and refuses to merge a dataset with itself (issue 16)."""

import pytest

from randomization.dataset.info import dataset_info
from randomization.dataset.merge import merge
from randomization.dataset.reader import DatasetReader
from randomization.dataset.validate import validate
from randomization.factory import GenerateConfig, generate
from randomization.specs import PRESETS
from tests.randomization.fake_factory import fake_shards


@pytest.fixture()
def sources(tmp_path, monkeypatch):
    fake_shards(monkeypatch, {"tacsim/PegInHole-v0": {1}}, [])
    a = tmp_path / "a"
    generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=3, out=str(a), spec=PRESETS["full"]),
             progress=False)
    b = tmp_path / "b"
    generate(GenerateConfig(tasks=("tacsim/PlateWiping-v0", "tacsim/PegInHole-v0"), episodes=2, out=str(b),
                            spec=PRESETS["paper-grasp"], seed=4), progress=False)
    return a, b


def test_merge_renumbers_keeps_draws_and_reports_the_sources_randomization(sources, tmp_path):
    a, b = sources
    out = tmp_path / "merged"
    merge(out, [a, b])
    assert validate(out) == []
    r = DatasetReader(out)
    assert sorted(r.episodes) == list(range(3 + 4))  # 0..N-1, whatever the sources' numbering
    ra, rb = DatasetReader(a), DatasetReader(b)
    src_draws = sorted((m["draw_index"], ra.episode_meta(e)["draw"]["task"]) for e, m in ra.episodes.items()) + \
        sorted((m["draw_index"], rb.episode_meta(e)["draw"]["task"]) for e, m in rb.episodes.items())
    assert sorted((m["draw_index"], r.episode_meta(e)["draw"]["task"]) for e, m in r.episodes.items()) == sorted(src_draws)
    info = dataset_info(out)
    # Was "perturbations: none; randomization: none" for fully randomized sources.
    assert set(info["perturb"]) == {"grasp", "target", "height"} and set(info["dr"]) == {"visual", "physics", "tactile"}


def test_a_dataset_is_not_merged_with_itself(sources, tmp_path):
    a, _ = sources
    with pytest.raises(ValueError, match="given twice .*merging a dataset with itself"):
        merge(tmp_path / "m", [a, str(a) + "/"])
    assert not (tmp_path / "m").exists()


def test_merge_takes_out_like_every_verb_and_the_old_spelling_with_a_note(sources, tmp_path, capsys):
    from tacsim.cli.main import main
    a, b = sources
    assert main(["dataset", "merge", str(a), str(b), "--out", str(tmp_path / "new")]) == 0
    assert validate(tmp_path / "new") == [] and "deprecated" not in capsys.readouterr().err
    assert main(["dataset", "merge", str(tmp_path / "old"), str(a)]) == 0  # issue 33 item 8: still works
    assert "`merge OUT DIR...` is deprecated; use `merge" in capsys.readouterr().err
    assert validate(tmp_path / "old") == []
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["dataset", "merge", str(a), "--out", str(foreign)]) == 2
    assert "holds files tacsim did not write there (notes.txt)" in capsys.readouterr().err


def test_a_corpus_from_before_issue_30_is_not_merged_with_a_current_one(sources, tmp_path, monkeypatch):
    # The merge would declare observation.controller_target for frames that lack it: LeRobot cannot load it.
    a, _ = sources
    fake_shards(monkeypatch, {}, [], before_issue_30=True)
    old = tmp_path / "old"
    generate(GenerateConfig(tasks=("tacsim/PegInHole-v0",), episodes=1, out=str(old)), progress=False)
    with pytest.raises(ValueError, match=f"{old} was made before observation.controller_target was recorded "
                                         rf"\(issue 30\), {a} records it: regenerate the older corpus"):
        merge(tmp_path / "m", [a, old])
    assert not (tmp_path / "m").exists()
