"""A chessboard with OpenCV's marker dots, larger than the frame (detect/marked_chessboard.py): SB with
CALIB_CB_LARGER and CALIB_CB_MARKER on rendered partial views, with every corner's id right."""
import numpy as np
import pytest

from zhang_calib.core.errors import InputError
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.detect.errors import BoardNotFoundError
from zhang_calib.detect.marked_chessboard import find_marked_chessboard
from zhang_calib.detect.synthetic import apply_homography, pose_homography, render_view
from zhang_calib.targets import render_pattern

SPEC = BoardSpec("chessboard", 25, 17, "20mm", markers=True)
SIZE = (1200, 800)


def _view(rvec, tvec, spec=SPEC, f=900.0):
    board_image, px_per_m, origin = render_pattern(spec, 40)
    K = np.array([[f, 0.0, (SIZE[0] - 1) / 2], [0.0, f, (SIZE[1] - 1) / 2], [0.0, 0.0, 1.0]])
    H = pose_homography(K, rvec, tvec)
    return render_view(board_image, px_per_m, origin, H, SIZE), H


@pytest.mark.parametrize("rvec", [[0.05, -0.08, 0.02], [0.25, 0.1, np.pi], [-0.1, 0.3, np.pi / 2]])
@pytest.mark.parametrize("distance", [0.3, 0.35])
def test_a_partial_view_is_numbered_by_its_markers(rvec, distance):
    centre = SPEC.object_points().mean(axis=0)
    from zhang_calib.core.rotation import rodrigues_to_matrix

    R = rodrigues_to_matrix(np.array(rvec))
    tvec = np.array([0.01, -0.005, distance]) - R @ np.array([*centre, 0.0])  # near the frame's middle
    gray, H = _view(rvec, tvec)
    points, ids = find_marked_chessboard(gray, SPEC)
    truth = apply_homography(H, SPEC.object_points()[ids])
    inside = apply_homography(H, SPEC.object_points())
    inside = (inside[:, 0] > 30) & (inside[:, 0] < SIZE[0] - 30) & (inside[:, 1] > 30) & (inside[:, 1] < SIZE[1] - 30)
    assert len(ids) < SPEC.point_count  # the board is larger than the frame ...
    assert len(ids) > 0.8 * inside.sum()  # ... and most of what the frame shows is found
    assert len(np.unique(ids)) == len(ids)
    assert np.abs(points - truth).max() < 0.3  # every id is the corner it says


def test_without_its_markers_in_view_it_is_not_found():
    spec = BoardSpec("chessboard", 25, 17, "20mm", markers=True)
    tvec = np.array([-0.02, -0.02, 0.25])  # the board's top-left corner region: its middle is out of frame
    gray, _ = _view([0.0, 0.0, 0.0], tvec, spec)
    with pytest.raises(BoardNotFoundError, match="marker dots"):
        find_marked_chessboard(gray, spec)


def test_marker_settings_are_checked():
    with pytest.raises(InputError, match="only a chessboard takes the marker dots"):
        BoardSpec("circles", 5, 5, "20mm", markers=True)
    spec = BoardSpec.from_json(SPEC.to_json())
    assert spec.markers and spec.to_json()["markers"] is True and "marker dots" in spec.describe()


def test_a_lens_grid_chart_fills_the_frame_and_reaches_past_it():
    from zhang_calib.targets.lens_grid_chart import lens_grid_chart

    plan = lens_grid_chart(35.0, 36.0, 2.0, (1920, 1080))
    view_w, view_h = plan.view_m
    assert view_w == pytest.approx(2.0 * 36 / 35) and view_h == pytest.approx(view_w * 1080 / 1920)
    assert plan.spec.markers and plan.spec.square == pytest.approx(view_w / 30)
    # 15% past the view each way, to the next whole square.
    assert 1.3 * view_w <= plan.chart_m[0] < 1.3 * view_w + plan.spec.square
    assert 1.3 * view_h <= plan.chart_m[1] < 1.3 * view_h + plan.spec.square


@pytest.mark.parametrize("flags, message", [
    (["--focal-mm", "35"], "error: --fill-frame needs --sensor-mm, --distance, --image-size"),
    (["--focal-mm", "35", "--sensor-mm", "36", "--distance", "2", "--image-size", "1920x1080"],
     "error: --distance needs a unit"),
    (["--focal-mm", "35", "--sensor-mm", "36", "--distance", "2m", "--image-size", "1920", "--cols", "9"],
     "error: --fill-frame computes the chessboard's size; drop --cols"),
])
def test_fill_frame_refusals(tmp_path, capsys, flags, message):
    from zhang_calib.cli import main

    assert main(["pattern", "chessboard", "--fill-frame", *flags, "-o", str(tmp_path / "chart.svg")]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "chart.svg").exists()


def test_fill_frame_writes_the_chart_and_its_board_json(tmp_path, capsys):
    from zhang_calib.cli import main
    from zhang_calib.core.patterns import load_board_json

    assert main(["pattern", "chessboard", "--fill-frame", "--focal-mm", "50", "--sensor-mm", "24", "--distance",
                 "50cm", "--image-size", "1920x1080", "-o", str(tmp_path / "chart.svg")]) == 0
    assert "the frame sees 0.240 x 0.135 m there" in capsys.readouterr().out
    spec = load_board_json(tmp_path / "chart.json")
    assert spec.markers and (spec.cols, spec.rows) == (38, 21) and spec.square == pytest.approx(0.008)
    svg = (tmp_path / "chart.svg").read_text()
    assert svg.count('fill="#ffffff"/>') == 1 + 1  # the sheet's background and the one white dot


def test_a_chart_filling_the_frame_is_found_whole():
    # The default lens-grid chart (30 squares across the frame) straight-on: SB finds no 4 x 4 grid in a
    # picture that is all grid, and the detector must ask for a larger one.
    from zhang_calib.core.rotation import rodrigues_to_matrix
    from zhang_calib.targets.lens_grid_chart import lens_grid_chart

    spec = lens_grid_chart(30.0, 36.0, 2.0, (1280, 960)).spec
    board_image, px_per_m, origin = render_pattern(spec, 40)
    f = 30.0 / 36.0 * 1280
    K = np.array([[f, 0.0, 639.5], [0.0, f, 479.5], [0.0, 0.0, 1.0]])
    rvec = np.array([0.01, 0.01, 0.02])
    tvec = np.array([0.0, 0.0, 2.0]) - rodrigues_to_matrix(rvec) @ np.array([*spec.object_points().mean(axis=0), 0.0])
    H = pose_homography(K, rvec, tvec)
    gray = render_view(board_image, px_per_m, origin, H, (1280, 960))
    points, ids = find_marked_chessboard(gray, spec)
    inside = apply_homography(H, spec.object_points())
    inside = (inside[:, 0] > 30) & (inside[:, 0] < 1250) & (inside[:, 1] > 30) & (inside[:, 1] < 930)
    assert len(ids) > 0.95 * inside.sum()
    assert np.abs(points - apply_homography(H, spec.object_points()[ids])).max() < 0.3
