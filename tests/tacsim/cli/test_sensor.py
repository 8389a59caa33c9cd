"""`tacsim sensor calibrate` fits a calibration from a folder of presses (issue 17, requirement 3)."""

import numpy as np

from tacsim.cli.main import main
from tacsim.gelsight import calibration as cal
from tests.tacsim.gelsight.test_calibrated_optics import BALL_MM, SCALE, _known_calibration


def _folder(tmp_path, with_contacts=True):
    truth = _known_calibration()
    bg = np.rint(truth.background).astype(np.uint8)
    centres, radii = np.array([[80.0, 60.0], [60.0, 50.0], [100.0, 70.0]]), np.array([35.0, 30.0, 25.0])
    frames = np.stack([cal.render_ball(bg, truth.table, c, a, BALL_MM / SCALE) for c, a in zip(centres, radii)])
    folder = cal.write_press_folder(tmp_path / "frames", bg, frames, centres, radii)
    if not with_contacts:
        (folder / "contacts.csv").unlink()
    return folder


def test_calibrate_writes_a_calibration_the_sensor_reads(tmp_path, capsys):
    folder = _folder(tmp_path)
    out = tmp_path / "cal" / "mine.npz"
    args = ["sensor", "calibrate", "--frames", str(folder), "--ball-radius-mm", str(BALL_MM),
            "--mm-per-px", str(SCALE), "--out", str(out), "--bins", "31"]
    assert main(args) == 0
    assert "3 presses (0 contacts found, 3 given)" in capsys.readouterr().out
    c = cal.load_calibration(out)
    assert c.mm_per_px == SCALE and c.ball_radius_mm == BALL_MM and c.table.bins == 31
    assert main(args) == 0  # its own file may be replaced


def test_calibrate_finds_contacts_and_refuses_what_it_must(tmp_path, capsys):
    folder = _folder(tmp_path, with_contacts=False)
    out = tmp_path / "c.npz"
    base = ["sensor", "calibrate", "--frames", str(folder), "--ball-radius-mm", "2", "--mm-per-px", str(SCALE)]
    assert main([*base, "--out", str(out)]) == 0
    assert "3 contacts found" in capsys.readouterr().out
    foreign = tmp_path / "notes.npz"
    np.savez(foreign, x=np.zeros(2))
    for extra, message in ((["--out", str(foreign)], "is not a tacsim calibration"),
                           (["--out", str(tmp_path / "c.yaml")], "must end in .npz"),
                           (["--out", str(out), "--bins", "30"], "bins must be odd")):
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    assert main(["sensor", "calibrate", "--frames", str(tmp_path / "none"), "--ball-radius-mm", "2",
                 "--mm-per-px", "0.03", "--out", str(out)]) == 2
    assert "background.png" in capsys.readouterr().err
