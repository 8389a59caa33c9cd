"""`tacsim press` end to end: files written, contents consistent, bad input refused clearly."""

import json

import cv2
import numpy as np
import pytest
import trimesh

from tacsim.cli.main import main


def test_press_writes_everything_a_researcher_looks_at(tmp_path, capsys):
    out = tmp_path / "press"
    assert main(["press", "--indenter", "cube", "--radius-mm", "2.5", "--depth-mm", "0.4", "--out", str(out)]) == 0
    tactile = cv2.imread(str(out / "tactile.png"))
    reference = cv2.imread(str(out / "reference.png"))
    assert tactile.shape == reference.shape == (240, 320, 3)
    ind = np.load(out / "indentation.npy")
    assert ind.dtype == np.float32 and ind.shape == (240, 320)
    # A 5 mm cube face pressed flat: a square patch of 25 mm^2.
    area = (ind > 0).sum() * 0.0634 ** 2
    assert area == pytest.approx(25.0, rel=0.15)
    m = np.load(out / "markers.npz")
    assert m["initial"].shape == m["current"].shape == (63, 2)
    info = json.loads((out / "frame.json").read_text())
    assert info["normal_force_n"] > 0 and info["contact_area_mm2"] == pytest.approx(area, rel=1e-6)
    assert info["sensor_config"]["mm_per_px"] == pytest.approx(0.0634)
    sheet = cv2.imread(str(out / "contact_sheet.png"))
    assert sheet.shape[1] > 3 * 300
    assert np.abs(tactile.astype(int) - reference.astype(int)).max() > 30


def test_press_accepts_a_mesh_file(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=3.0)  # millimetres
    path = tmp_path / "ball.stl"
    mesh.export(path)
    out = tmp_path / "mesh"
    assert main(["press", "--indenter", str(path), "--depth-mm", "0.5", "--out", str(out)]) == 0
    ind = np.load(out / "indentation.npy")
    radius = np.sqrt((ind > 0).sum() / np.pi) * 0.0634
    assert radius == pytest.approx(np.sqrt(2 * 3.0 * 0.5 - 0.25), rel=0.12)


@pytest.mark.parametrize("argv, needle", [
    (["--depth-mm", "-0.5"], "--depth-mm must be >= 0"),
    (["--depth-mm", "nan"], "--depth-mm must be a finite number"),
    (["--depth-mm", "9"], "reaches through"),
    (["--depth-mm", "0.5", "--indenter", "/no/such/file.stl"], "neither one of sphere"),
    (["--depth-mm", "0.5", "--radius-mm", "0"], "--radius-mm must be positive"),
])
def test_bad_press_input_is_refused_with_a_reason(tmp_path, capsys, argv, needle):
    assert main(["press", *argv, "--out", str(tmp_path / "x")]) == 2
    assert needle in capsys.readouterr().err


def test_a_file_that_is_not_a_mesh_is_refused(tmp_path, capsys):
    bad = tmp_path / "notes.stl"
    bad.write_text("this is not a mesh")
    assert main(["press", "--indenter", str(bad), "--depth-mm", "0.5", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "notes.stl" in err and ("not a readable mesh" in err or "no triangles" in err)


def test_bad_sensor_yaml_is_refused(tmp_path, capsys):
    bad = tmp_path / "s.yaml"
    bad.write_text("width_px: 0\n")
    assert main(["press", "--depth-mm", "0.5", "--sensor", str(bad), "--out", str(tmp_path / "x")]) == 2
    assert "width_px must be a positive integer" in capsys.readouterr().err
