"""Bad parameters raise AssetParameterError naming the parameter that is wrong."""

from __future__ import annotations

import dataclasses

import pytest

import assets
from assets.errors import AssetParameterError
from assets.registry import ASSETS
from assets.spec import CoacdSettings, params_from_overrides

PARAM_CLASSES = sorted({spec.params_cls for spec in ASSETS.values()}, key=lambda c: c.__name__)

CASES = [
    # (class, field, bad value, words the message must contain)
    (assets.LightbulbParams, "bulb_diameter_mm", -60.0, "> 0"),
    (assets.LightbulbParams, "socket_clearance_mm", 0.0, "> 0"),
    (assets.LightbulbParams, "socket_clearance_mm", 1.5, "thread_depth_mm"),
    (assets.LightbulbParams, "neck_diameter_mm", 30.0, "minor diameter"),
    (assets.LightbulbParams, "overall_length_mm", 60.0, "glass"),
    (assets.LightbulbParams, "engagement_depth_mm", 19.0, "thread_length_mm"),
    (assets.LightbulbParams, "wall_segments", 3, "integer"),
    (assets.PlugParams, "pin_diameter_mm", -4.0, "> 0"),
    (assets.PlugParams, "clearance_mm", 0.0, "> 0"),
    (assets.PlugParams, "clearance_mm", -0.2, "> 0"),
    (assets.PlugParams, "pin_spacing_mm", 4.5, "holes merge"),
    (assets.PlugParams, "socket_height_mm", 15.0, "hole depth"),
    (assets.PegParams, "round_diameter_mm", -12.0, "> 0"),
    (assets.PegParams, "clearance_mm", 0.0, "> 0"),
    (assets.PegParams, "hole_depth_mm", 30.0, "floor"),
    (assets.PegParams, "peg_length_mm", 10.0, "hole_depth_mm"),
    (assets.PegParams, "hole_spacing_mm", 10.0, "holes merge"),
    (assets.PegTransferParams, "clearance_mm", 0.0, "> 0"),
    (assets.PegTransferParams, "ring_outer_diameter_mm", 8.0, "ring wall"),
    (assets.PegTransferParams, "post_pitch_mm", 10.0, "ring diameter"),
    (assets.PlateParams, "well_diameter_mm", 215.0, "rim"),
    (assets.PlateParams, "thickness_mm", float("nan"), "finite"),
    (assets.WipingToolParams, "knob_diameter_mm", 10.0, "neck_diameter_mm"),
    (assets.WipingToolParams, "handle_height_mm", 20.0, "knob"),
    (assets.FingertipParams, "gel_thickness_mm", -4.0, "> 0"),
    (assets.FingertipParams, "sensing_length_mm", 30.0, "fit on the gel"),
    (assets.FingertipParams, "gel_length_mm", 40.0, "housing"),
]


@pytest.mark.parametrize("cls,field,value,words", CASES, ids=[f"{c.__name__}.{f}={v}" for c, f, v, _ in CASES])
def test_bad_parameter_names_the_field(cls, field, value, words):
    with pytest.raises(AssetParameterError) as err:
        cls(**{field: value})
    msg = str(err.value)
    assert f"{cls.__name__}.{field}=" in msg and words in msg, msg


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
def test_defaults_are_valid_and_clearances_small(cls):
    p = cls()
    for f in dataclasses.fields(p):
        if "clearance" in f.name and cls is not assets.PegTransferParams:  # rings fit loosely by design
            assert 0 < getattr(p, f.name) <= 0.5


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
def test_every_mm_field_rejects_negative(cls):
    for f in dataclasses.fields(cls):
        if f.name.endswith("_mm"):
            with pytest.raises(AssetParameterError, match=f"{cls.__name__}.{f.name}="):
                cls(**{f.name: -1.0})


def test_coacd_settings_validate():
    with pytest.raises(AssetParameterError, match="CoacdSettings.threshold="):
        CoacdSettings(threshold=0.0)
    with pytest.raises(AssetParameterError, match="CoacdSettings.max_convex_hull="):
        CoacdSettings(max_convex_hull=0)


def test_cli_overrides_are_typed_and_checked():
    p = params_from_overrides(assets.PegParams, {"clearance_mm": "0.25", "round_hole_segments": "48"})
    assert p.clearance_mm == 0.25 and p.round_hole_segments == 48
    with pytest.raises(AssetParameterError, match="no parameter 'clearence_mm'"):
        params_from_overrides(assets.PegParams, {"clearence_mm": "0.25"})
    with pytest.raises(AssetParameterError, match="PegParams.clearance_mm="):
        params_from_overrides(assets.PegParams, {"clearance_mm": "abc"})


def test_build_rejects_params_of_another_asset(tmp_path):
    with pytest.raises(AssetParameterError, match="takes PegParams"):
        assets.build_asset("peg_round", assets.PlugParams(), cache_dir=tmp_path)
    with pytest.raises(assets.UnknownAssetError, match="unknown asset 'teapot'"):
        assets.build_asset("teapot", cache_dir=tmp_path)
