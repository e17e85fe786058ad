"""The command line and the panel reach the core by one options path and one board builder: the same
settings give the same CalibrationOptions, the same BoardSpec and the identical calibration."""
import argparse

import bpy
import numpy as np
import pytest

from conftest import SAMPLES
from zhang_calib.blender import settings_bridge
from zhang_calib.cli.calibrate import add_calibration_arguments, options_from_args
from zhang_calib.cli.pattern_options import add_pattern_arguments, spec_from_args
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.options import DEFAULTS, CalibrationOptions
from zhang_calib.detect import detect_photos


def cli_args(words):
    parser = argparse.ArgumentParser()
    add_calibration_arguments(parser)
    add_pattern_arguments(parser)
    return parser.parse_args(words)


@pytest.mark.parametrize("words, panel", [
    ([], {}),
    (["--robust"], {"robust": "huber"}),
    (["--robust", "cauchy", "--outlier-sigma", "3"], {"robust": "cauchy", "outlier_sigma": 3.0}),
    (["--model", "radial3", "--fix-aspect", "--fix", "k3=0.01"], {"model": "radial3", "fix_aspect": True,
                                                                   "fixed": "k3=0.01"}),
    (["--fix-principal-point", "--free-skew"], {"fix_principal_point": True, "free_skew": True}),
])
def test_same_settings_same_options(addon, words, panel):
    settings = bpy.context.scene.zhang_calib
    for key, value in panel.items():
        setattr(settings, key, value)
    assert settings_bridge.calibration_options(settings) == options_from_args(cli_args(words))


def test_defaults_are_the_cores(addon):
    assert settings_bridge.calibration_options(bpy.context.scene.zhang_calib) == DEFAULTS == CalibrationOptions()
    assert options_from_args(cli_args([])) == DEFAULTS


def test_options_round_trip_through_the_panel(addon):
    settings = bpy.context.scene.zhang_calib
    options = CalibrationOptions(model="radial2", fix_aspect=True, fixed={"k2": 0.0}, robust="huber",
                                 outlier_sigma=3.5)
    settings_bridge.apply_calibration_options(settings, options)
    assert settings_bridge.calibration_options(settings) == options


def test_same_board_from_both(addon):
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    cli = spec_from_args(cli_args(["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]))
    assert settings_bridge.board_spec(settings) == cli
    settings.pattern, settings.cols, settings.rows = "charuco", 5, 7
    settings.square, settings.marker, settings.dictionary = 0.03, 0.022, "DICT_4X4_50"
    cli = spec_from_args(cli_args(["--pattern", "charuco", "--squares-x", "5", "--squares-y", "7", "--square", "30mm",
                                   "--marker", "22mm", "--dictionary", "DICT_4X4_50"]))
    assert settings_bridge.board_spec(settings) == cli


def test_the_identical_calibration_from_the_cli_and_the_panel(addon, tmp_path):
    settings = bpy.context.scene.zhang_calib
    settings.robust = "huber"  # the case that used to differ: the CLI dropped outliers, the panel did not
    obs = detect_photos([SAMPLES], settings_bridge.board_spec(settings), workers=1).observations
    panel = calibrate(obs, settings_bridge.calibration_options(settings))
    cli = calibrate(obs, options_from_args(cli_args(["--robust"])))
    np.testing.assert_array_equal(panel.K, cli.K)
    assert panel.distortion == cli.distortion and panel.rejected == cli.rejected and panel.rms_px == cli.rms_px
