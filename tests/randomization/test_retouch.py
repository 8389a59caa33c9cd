"""`tacsim dataset retouch` (issue 32, requirement 2): a corpus's touch made again from its touch record.
With the source's own sensor and draws it reproduces every stream of the source exactly; new draws
change the touch and nothing else; it resumes, and refuses what it cannot serve."""

import dataclasses
import json

import numpy as np
import pytest

from randomization.dataset.reader import DatasetReader
from randomization.dataset.validate import validate
from randomization.factory import GenerateConfig, generate
from randomization.retouch import RetouchConfig, RetouchError, retouch
from randomization.specs import RandomizationSpec
from tacsim.cli.main import main

TASK = "tacsim/PegInHole-v0"
SPEC = RandomizationSpec(dr=("tactile",))
TOUCH = ("observation.tactile.image", "observation.tactile.markers")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    out = tmp_path_factory.mktemp("retouch") / "src"
    generate(GenerateConfig(tasks=(TASK,), episodes=2, out=str(out), seed=5, shard_size=1, camera_size=32,
                            tactile_scale=0.25, spec=SPEC, max_steps=12, keep_failures=True), progress=False)
    return out


def _episodes(root):
    r = DatasetReader(root)
    return r, [r.episode(e) for e in sorted(r.episodes)]


def _same(a, b, keys):
    for k in keys:
        assert np.array_equal(a[k], b[k]), k


def test_same_sensor_retouch_reproduces_the_source_exactly_and_resumes(source, tmp_path):
    dst = tmp_path / "same"
    summary = retouch(RetouchConfig(src=str(source), out=str(dst)), progress=False)
    assert validate(dst) == []
    rs, src_eps = _episodes(source)
    rd, dst_eps = _episodes(dst)
    assert summary["episodes"] == len(src_eps) == len(dst_eps) and summary["new_frames"] == len(rs)
    assert set(rd.video_keys) == set(rs.video_keys) and set(rd.numeric_keys) == set(rs.numeric_keys)
    for e, (a, b) in enumerate(zip(src_eps, dst_eps)):
        _same(a, b, [k for k in a if k != "index"])  # the touch streams and every other one, bit for bit
        meta = rd.episode_meta(e)
        assert meta["retouch"]["variant"] == 0 and meta["draw"] == rs.episode_meta(e)["draw"]
        for x, y in zip(rs.touch_records(e), rd.touch_records(e)):  # the record travels with the corpus
            assert x.noise_index == y.noise_index and x.rendered == y.rendered
    info = json.loads((dst / "meta" / "info.json").read_text())
    assert info["retouched_from"] == str(source) and info["tacsim_touch_record"]
    before = {p: p.stat().st_mtime_ns for p in dst.rglob("*.mp4")}
    again = retouch(RetouchConfig(src=str(source), out=str(dst)), progress=False)
    assert again["new_frames"] == 0 and {p: p.stat().st_mtime_ns for p in dst.rglob("*.mp4")} == before
    with pytest.raises(RetouchError, match="another retouch \\(differs in dr_tactile, seed, variants\\)"):
        retouch(RetouchConfig(src=str(source), out=str(dst), dr_tactile=True, seed=9, variants=2), progress=False)


def test_new_draws_change_the_touch_and_nothing_else(source, tmp_path):
    dst = tmp_path / "variants"
    # The source's seed and tactile ranges: variant 0 draws what the source drew.
    assert main(["dataset", "retouch", str(source), "--out", str(dst), "--dr", "tactile", "--variants", "2"]) == 0
    assert validate(dst) == []
    rs, src_eps = _episodes(source)
    rd, dst_eps = _episodes(dst)
    assert len(dst_eps) == 2 * len(src_eps)
    for i, a in enumerate(src_eps):
        v0, v1 = dst_eps[2 * i], dst_eps[2 * i + 1]
        numbering = ("index", "episode_index")  # K episodes per source episode: numbered anew
        _same(a, v0, [k for k in a if k not in numbering])
        _same(a, v1, [k for k in a if k not in (*numbering, *TOUCH)])
        assert not np.array_equal(a["observation.tactile.image"], v1["observation.tactile.image"])
        assert rd.episode_meta(2 * i + 1)["retouch"]["tactile"] != rs.episode_meta(i)["draw"]["values"]["tactile"]


def test_retouch_refuses_what_it_cannot_serve(source, tmp_path, capsys):
    bare = tmp_path / "bare"
    generate(GenerateConfig(tasks=(TASK,), episodes=1, out=str(bare), shard_size=1, camera_size=32, tactile_scale=0.25,
                            max_steps=3, keep_failures=True, touch_record=False), progress=False)
    with pytest.raises(RetouchError, match="no touch record.*`tacsim generate`"):
        retouch(RetouchConfig(src=str(bare), out=str(tmp_path / "x")), progress=False)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="is not empty"):
        retouch(RetouchConfig(src=str(source), out=str(foreign)), progress=False)
    assert (foreign / "notes.txt").read_text() == "mine" and len(list(foreign.iterdir())) == 1
    from tacsim.gelsight.config import load_sensor_config
    big = tmp_path / "big.yaml"
    load_sensor_config().replace(width_px=400).save_yaml(big)
    with pytest.raises(RetouchError, match="the record serves a 80 x 60 px sensor.*is 100 x 60 px"):
        retouch(RetouchConfig(src=str(source), out=str(tmp_path / "y"), sensor=str(big)), progress=False)
    # A calibration fitted on frames of a quarter of the gel: refused, not edge-replicated over the rest.
    from tacsim.gelsight import calibration as cal
    small = cal.Calibration(background=np.full((30, 40, 3), 90.0, np.float32),
                            table=cal.GradientTable(np.zeros((31, 31, 3), np.float32), np.ones((31, 31), np.int64), 1.0),
                            mm_per_px=0.127, blur_mm=0.1, ball_radius_mm=2.0, source="test").save(tmp_path / "small.npz")
    with pytest.raises(RetouchError, match=r"40 x 30 px frames .* cover less than 80% of the record's 20.3 x 15.2 mm"):
        retouch(RetouchConfig(src=str(source), out=str(tmp_path / "v"), calibration=str(small)), progress=False)
    with pytest.raises(RetouchError, match="needs --dr tactile"):
        RetouchConfig(src=str(source), out=str(tmp_path / "z"), variants=2)
    assert main(["dataset", "retouch", str(source), "--out", str(tmp_path / "w"), "--dr", "visual"]) == 2
    assert "only tactile" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists() and not (tmp_path / "v").exists()


def test_another_calibration_or_sensor_changes_the_touch_and_nothing_else(source, tmp_path):
    """The user's own sensor: a calibration (here a synthetic one, as `tacsim sensor calibrate` writes),
    or another sensor YAML of the same geometry (the analytic optics), re-touches the same corpus."""
    import dataclasses

    from tacsim.gelsight import calibration as cal
    from tacsim.gelsight.config import load_sensor_config
    rng = np.random.default_rng(1)
    bins = 31
    table = (rng.normal(0, 20, (bins, bins, 3))).astype(np.float32)
    mine = cal.Calibration(background=np.full((120, 160, 3), 90.0, np.float32),
                           table=cal.GradientTable(table, np.ones((bins, bins), np.int64), 1.0), mm_per_px=0.127,
                           blur_mm=0.1, ball_radius_mm=2.0, source="test").save(tmp_path / "mine.npz")
    analytic = tmp_path / "analytic.yaml"
    shipped = load_sensor_config()
    shipped.replace(optics=dataclasses.replace(shipped.optics, calibration=None)).save_yaml(analytic)
    rs, src_eps = _episodes(source)
    for name, kw in (("calib", {"calibration": str(mine)}), ("analytic", {"sensor": str(analytic)})):
        dst = tmp_path / name
        retouch(RetouchConfig(src=str(source), out=str(dst), **kw), progress=False)
        assert validate(dst) == []
        rd, dst_eps = _episodes(dst)
        assert rd.info["tacsim_sensor"]["id"] != rs.info["tacsim_sensor"]["id"]
        for a, b in zip(src_eps, dst_eps):
            _same(a, b, [k for k in a if k not in ("index", *TOUCH)])
            assert not np.array_equal(a["observation.tactile.image"], b["observation.tactile.image"]), name
    with pytest.raises(ValueError, match="not a tacsim calibration"):
        np.savez(tmp_path / "bad.npz", x=np.zeros(3))
        retouch(RetouchConfig(src=str(source), out=str(tmp_path / "bad"), calibration=str(tmp_path / "bad.npz")),
                progress=False)


def test_compare_touch_shows_real_before_and_after_side_by_side(source, tmp_path, capsys):
    """Issue 32 requirement 6: `tacsim dataset compare-touch` puts a re-touched episode's touch beside its source's
    and the real sensor's presses, at its hardest-pressing frames; it finds the source itself."""
    import cv2

    from tacsim.gelsight import calibration as cal
    presses = tmp_path / "presses"
    bg = np.full((60, 80, 3), 100, np.uint8)
    frames = np.repeat(bg[None], 2, 0).copy()
    frames[:, 20:30, 30:40] = 200
    cal.write_press_folder(presses, bg, frames, [[35, 25], [35, 25]], [5, 5])
    dst = tmp_path / "mine"
    retouch(RetouchConfig(src=str(source), out=str(dst), dr_tactile=True, seed=9), progress=False)
    out = tmp_path / "cmp.png"
    assert main(["dataset", "compare-touch", str(dst), "--episode", "0", "--real", str(presses), "--frames", "3",
                 "--out", str(out)]) == 0
    img = cv2.imread(str(out))[..., ::-1]
    touch = DatasetReader(source).episode(0)["observation.tactile.image"]
    h, w = 160, int(round(touch.shape[2] * 160 / touch.shape[1]))
    assert img.shape == (3 * h, int(round(80 * h / 60)) + 2 * w, 3)  # three rows: real | before | after
    x0 = int(round(80 * h / 60))
    before, after = img[20:, x0:x0 + w].astype(int), img[20:, x0 + w:].astype(int)
    assert np.abs(before - after).mean() > 0.5  # new tactile draws: the two columns differ
    # A corpus that was not re-touched names the fix; a user's file is never replaced.
    assert main(["dataset", "compare-touch", str(source), "--episode", "0", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--source SRC" in err[0]
    mine = tmp_path / "user.png"
    mine.write_bytes(b"mine")
    assert main(["dataset", "compare-touch", str(dst), "--episode", "0", "--out", str(mine)]) == 2
    assert mine.read_bytes() == b"mine"
