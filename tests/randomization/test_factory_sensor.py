"""`tacsim generate --sensor YAML`: a corpus made with another sensor model records that model, and its
touch differs from the shipped sensor's on the same episodes (issue 17, requirement 5)."""

import dataclasses
import json

import numpy as np
import pytest
import yaml

from randomization.dataset.reader import DatasetReader
from randomization.dataset.writer import list_manifests
from randomization.factory import GenerateConfig, generate
from tacsim.gelsight.config import DEFAULT_CONFIG_PATH, load_sensor_config, sensor_model_id

TASK = "tacsim/PegInHole-v0"
TACTILE = "observation.tactile.image"


def _config(out, **kw):
    # One episode of a few steps, kept whatever the expert does: enough to compare the two sensors' frames.
    return GenerateConfig(tasks=(TASK,), episodes=1, out=str(out), seed=2, shard_size=1, camera_size=32,
                          tactile_scale=0.25, max_steps=4, keep_failures=True, mode="cmp", **kw)


@pytest.fixture(scope="module")
def corpora(tmp_path_factory):
    root = tmp_path_factory.mktemp("sensor")
    data = yaml.safe_load(DEFAULT_CONFIG_PATH.read_text())
    data["optics"].pop("calibration")  # the analytic LED model, everything else as shipped
    analytic = root / "analytic.yaml"
    analytic.write_text(yaml.safe_dump(data, sort_keys=False))
    generate(_config(root / "default"), progress=False)
    generate(_config(root / "analytic", sensor=str(analytic)), progress=False)
    return root, analytic


def test_a_corpus_records_the_sensor_it_was_made_with(corpora):
    root, analytic = corpora
    want = sensor_model_id(load_sensor_config(analytic))
    assert want != sensor_model_id()
    info = json.loads((root / "analytic" / "meta" / "info.json").read_text())
    assert info["tacsim_sensor"]["id"] == want
    assert info["tacsim_sensor"]["config"]["optics"]["calibration"] is None
    assert info["tacsim_generate"]["sensor"] == str(analytic.resolve())
    assert [m["versions"]["sensor_model"] for m in list_manifests(root / "analytic")] == [want]
    default = json.loads((root / "default" / "meta" / "info.json").read_text())
    assert default["tacsim_sensor"]["id"] == sensor_model_id() and default["tacsim_generate"]["sensor"] is None


def test_a_cmp_corpus_records_the_controller_target_too(corpora):
    # Issue 30: in every mode (a CMP corpus does not need it, but one factory records one set of states).
    from tasks.env import CONTROLLER_TARGET
    r = DatasetReader(corpora[0] / "default")
    assert r.info["features"][CONTROLLER_TARGET]["shape"] == [6]
    ep = r.episode(0)
    assert ep[CONTROLLER_TARGET].shape == (len(ep["observation.state"]), 6)
    np.testing.assert_allclose(ep[CONTROLLER_TARGET][0], ep["observation.state"][0, :6], atol=1e-6)


def test_the_same_episode_with_another_sensor_differs_only_in_touch(corpora):
    root, _ = corpora
    a, d = DatasetReader(root / "analytic").episode(0), DatasetReader(root / "default").episode(0)
    assert np.array_equal(a["observation.state"], d["observation.state"])  # optics do not change the physics
    diff = np.abs(a[TACTILE].astype(int) - d[TACTILE].astype(int)).mean()
    assert diff > 10, diff  # grey LED background against the real sensor's pink-olive frame


def test_another_sensor_cannot_resume_the_folder(corpora):
    root, _ = corpora
    with pytest.raises(ValueError, match="different generate command.*differs in sensor"):
        generate(_config(root / "analytic"), progress=False)


def test_the_shipped_yaml_named_explicitly_is_the_default_command(corpora, monkeypatch):
    root, _ = corpora
    assert _config(root, sensor=str(DEFAULT_CONFIG_PATH)).sensor is None
    monkeypatch.chdir(root)  # a relative spelling is stored resolved
    assert _config(root, sensor="analytic.yaml").sensor == str((root / "analytic.yaml").resolve())


def test_a_bad_sensor_path_is_one_line_naming_the_fix(tmp_path, capsys):
    from tacsim.cli.main import main
    args = ["generate", "--task", "PegInHole", "--episodes", "1", "--out", str(tmp_path / "x")]
    assert main(args + ["--sensor", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--sensor: sensor config" in err and "not found; pass a YAML like" in err and "\n" not in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("width_px: -3\n")
    assert main(args + ["--sensor", str(bad)]) == 2
    assert "width_px must be a positive integer" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # refused before the folder is claimed
    with pytest.raises(ValueError, match="--sensor"):
        dataclasses.replace(_config(tmp_path / "y"), sensor=str(tmp_path / "missing.yaml"))
