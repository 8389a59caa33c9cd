"""The verbs end to end on the synthetic corpus: train tactile-ae, train cmp (frozen AE), inspect."""

import json

from tacsim.cli.main import main


def test_train_and_inspect_verbs(corpus, tmp_path, capsys):
    ae, cmp, ins = tmp_path / "ae.pt", tmp_path / "cmp.pt", tmp_path / "inspect"
    common = ["--preset", "smoke", "--steps", "4", "--quiet"]
    assert main(["train", "tactile-ae", "--data", str(corpus), "--out", str(ae), "--feature-norm", "group", *common]) == 0
    assert main(["train", "cmp", "--data", str(corpus), "--tactile-ae", str(ae), "--out", str(cmp), *common]) == 0
    written = json.loads((tmp_path / "cmp.pt.metrics.json").read_text())
    assert written["metrics"]["step"] == 4 and written["config"]["model"]["tactile"]["feature_norm"] == "group"
    assert main(["cmp", "inspect", str(cmp), "--data", str(corpus), "--out", str(ins), "--tsne-points", "60"]) == 0
    for name in ("frames.csv", "primitives.npz", "summary.json", "tsne.png", "sigma.png", "recon.png"):
        assert (ins / name).stat().st_size > 0, name
    rows = (ins / "frames.csv").read_text().splitlines()
    assert rows[0].split(",") == ["episode", "frame", "task", "phase", "contact", "sigma", "code", "rec_mse",
                                  "sensor_contact"] and len(rows) == 181
    summary = json.loads((ins / "summary.json").read_text())["metrics"]
    assert summary["contact_source"] == "contact.environment" and summary["frames_free"] > 0


def test_user_errors_are_one_line(corpus, tmp_path, capsys):
    rc = main(["train", "cmp", "--data", str(corpus), "--out", str(tmp_path / "x.pt"), "--preset", "smoke",
               "--views", "wrist,side", "--steps", "1", "--quiet"])
    assert rc == 2
    assert "missing camera stream 'observation.images.side'" in capsys.readouterr().err
    assert main(["train", "cmp", "--data", str(corpus), "--init", str(tmp_path / "none.pt"),
                 "--out", str(tmp_path / "y.pt"), "--preset", "smoke", "--quiet"]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_train_policy_takes_threads_like_the_other_trainers(monkeypatch, tmp_path):
    """Issue 33 item 8: `train policy` had no --threads (train tactile-ae and cmp do)."""
    import policy.family.trainer as trainer
    seen = {}
    monkeypatch.setattr(trainer, "train_policy", lambda *a, **kw: seen.update(kw) or {"step": 0})
    assert main(["train", "policy", "--method", "vla", "--data", str(tmp_path), "--out", str(tmp_path / "p.pt"),
                 "--preset", "smoke", "--steps", "3", "--threads", "2", "--quiet"]) == 0
    assert seen["train_cfg"].num_threads == 2 and seen["train_cfg"].steps == 3


def test_train_policy_image_size_overrides_the_preset(monkeypatch, tmp_path, capsys):
    """A corpus rendered at 128 px can train at 128 px (the localisation pilot of issue 30); below the
    ResNet's 32 px floor is a one-line error."""
    import policy.family.trainer as trainer
    seen = {}
    monkeypatch.setattr(trainer, "train_policy", lambda *a, **kw: seen.update(kw) or {"step": 0})
    base = ["train", "policy", "--method", "vla", "--data", str(tmp_path), "--out", str(tmp_path / "p.pt"),
            "--preset", "cpu", "--quiet"]
    assert main(base + ["--image-size", "128"]) == 0
    assert seen["model_cfg"].obs.image_size == 128 and seen["model_cfg"].obs.grid == 4
    assert seen["model_cfg"].obs.resnet_width == 16  # the rest of the preset stays
    assert main(base + ["--image-size", "16"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "image_size must be >= 32" in err[0]


def test_train_policy_n_obs_steps_is_diffusion_policys(monkeypatch, tmp_path, capsys):
    import policy.family.trainer as trainer
    seen = {}
    monkeypatch.setattr(trainer, "train_policy", lambda *a, **kw: seen.update(kw) or {"step": 0})
    base = ["train", "policy", "--data", str(tmp_path), "--out", str(tmp_path / "p.pt"), "--quiet", "--n-obs-steps", "1"]
    assert main(base + ["--method", "dp"]) == 0 and seen["model_cfg"].dp.n_obs_steps == 1
    assert main(base + ["--method", "vla"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "applies to the Diffusion Policy methods" in err[0]
