"""What the panel says, drawn as an artist sees it (a stand-in layout records the labels, as in
test_panels.py): a build made from an earlier calibration is called stale with a Rebuild button and no
lens message of the old lens; the colour warning goes once Standard View is pressed; warnings name the
panel's controls, never the command line's flags; a pattern that looks the same turned by 180 degrees
is said in the Pattern box; the busy line keeps its whole text; what Detect said besides its summary
stays under the photo list."""
from __future__ import annotations

import ast
from pathlib import Path

import bpy
import pytest

from conftest import REPO, SAMPLES
from test_panels import draw


def _texts(panel: str) -> str:
    return " ".join(draw(panel).texts)


def _built(model: str = "auto"):
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    settings.model = model
    assert bpy.ops.zhangcalib.add_photos(directory=str(SAMPLES), whole_folder=True) == {"FINISHED"}
    assert bpy.ops.zhangcalib.do_all() == {"FINISHED"}
    return settings


def test_calibrate_after_build_marks_the_build_stale_and_rebuild_clears_it(addon):
    from zhang_calib.blender.panels.common import STALE_BUILD, build_is_stale, next_step

    settings = _built()
    main = draw("ZHANGCALIB_PT_main")
    assert "POLYNOMIAL holds this lens exactly" in " ".join(main.texts) and not build_is_stale(settings.name)
    # Calibrate again with the same settings: the same calibration, nothing stale.
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"} and not build_is_stale(settings.name)
    settings.model = "brown"
    assert bpy.ops.zhangcalib.calibrate() == {"FINISHED"}
    assert build_is_stale(settings.name) and next_step(bpy.context) == STALE_BUILD
    main = draw("ZHANGCALIB_PT_main")
    shown = " ".join(main.texts)
    assert "The scene was built from an earlier calibration: Rebuild" in shown
    assert main.operators.count("zhangcalib.build_scene") == 2  # Build Scene, and Rebuild by the line
    assert "Build Scene said" not in shown and "holds this lens" not in shown  # the old lens's messages
    lens = _texts("ZHANGCALIB_PT_clip_lens")
    assert "The built clip has an earlier calibration's lens: Rebuild" in lens and "The built clip uses" not in lens
    assert "Lens model: Brown" in _texts("ZHANGCALIB_PT_results")  # the results are the current ones
    assert bpy.ops.zhangcalib.build_scene() == {"FINISHED"}
    assert not build_is_stale(settings.name)
    shown = _texts("ZHANGCALIB_PT_main")
    assert "earlier calibration" not in shown and "BROWN holds this lens exactly" in shown
    assert "The built clip uses Brown" in _texts("ZHANGCALIB_PT_clip_lens")


def test_the_colour_warning_goes_once_standard_view_is_pressed(addon):
    _built()
    main = draw("ZHANGCALIB_PT_main")
    assert "alters plates" in " ".join(main.texts) and "zhangcalib.use_standard_view" in main.operators
    assert bpy.ops.zhangcalib.use_standard_view() == {"FINISHED"}
    main = draw("ZHANGCALIB_PT_main")
    assert "alters plates" not in " ".join(main.texts) and "zhangcalib.use_standard_view" not in main.operators
    bpy.context.scene.view_settings.view_transform = "AgX"  # and back, if the artist sets it again
    assert "alters plates" in _texts("ZHANGCALIB_PT_main")


def test_the_busy_line_keeps_its_whole_text(addon):
    from zhang_calib.blender.panels import text

    settings = bpy.context.scene.zhang_calib
    settings.busy, settings.status_text = True, "Detecting: 12 of 17 photos done (Esc cancels)"
    text.begin_redraw()
    main = draw("ZHANGCALIB_PT_main")
    assert settings.status_text in " ".join(main.texts) and "zhangcalib.cancel_detection" in main.operators
    assert not [t for t, need, room in text.FIT_LOG if need > room]


def test_a_pattern_that_looks_the_same_turned_half_round_is_said_in_the_pattern_box(addon, tmp_path):
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows = "chessboard", 9, 6
    assert "180 degrees" not in _texts("ZHANGCALIB_PT_pattern")
    settings.cols = 8  # 8 + 6 is even: the board looks the same turned by half a turn
    assert "looks the same turned by 180 degrees" in _texts("ZHANGCALIB_PT_pattern")
    # Detect says it too, in its report; under the photo list only its other notes stay.
    settings.photos.add().filepath = str(SAMPLES / "left01.jpg")
    settings.cols = 9
    (tmp_path / "not a photo.jpg").write_bytes(b"not a jpeg")
    settings.photos.add().filepath = str(tmp_path / "not a photo.jpg")
    assert bpy.ops.zhangcalib.detect() == {"FINISHED"}
    assert "1 of 2 photos left out" in settings.detect_messages
    assert "1 of 2 photos left out" in _texts("ZHANGCALIB_PT_photos")
    settings.cols = 8
    with pytest.raises(RuntimeError, match="found in none"):  # nothing at 8 x 6; the report says the symmetry
        bpy.ops.zhangcalib.detect()
    assert "180 degrees" not in settings.detect_messages


def test_core_sentences_name_the_panels_controls():
    from zhang_calib.blender.wording import FLAG, panel_words

    cases = {
        "3 point(s) look like wrong corners (beyond 4 sigma and unlike their neighbours): left05.jpg 3; calibrate "
        "with --robust to drop them": "calibrate with Robust set to Huber or Cauchy to drop them",
        "fx and fy agree within 2 sigma (533.10 and 533.51 px, difference +/- 0.6 px): --fix-aspect is supported by "
        "the data": "Fix aspect is supported by the data",
        "the principal point is poorly determined (cx +/- 40 px): add views with the board turned about the vertical "
        "and the horizontal axes, or use --fix-principal-point": "or tick Fix principal point",
        "the calibration came out meaningless (the RMS is 400 px): probably an outlier among the points (a corner of "
        "another object, a misordered board); try --robust, and look at the views with --debug-dir":
            "try Robust set to Huber, and look at the views with Show Detection",
        "no 9 x 6 chessboard found; --cols/--rows count inner corners (squares minus one)":
            "Columns/Rows count inner corners",
        "a charuco board needs a marker length (--marker), smaller than the square": "(Marker)",
        "the plate needs the squeeze it was desqueezed by: give it with --fix rescale=2":
            "give it with Fix rescale=2",
        "rig.json is a rig of 2 cameras (left, right); choose one with --camera NAME, e.g. --camera left":
            "rig.json is a rig of 2 cameras (left, right); build it with Build Rig from File (Rigs)",
        "12 photo(s) not found (looked in /shots): left01.jpg ...; their cameras have no background. Give the "
        "photos' folder (--photos FOLDER on the command line, or Add Photos in the panel)":
            "Give the photos' folder (Add Photos)",
    }
    for sentence, words in cases.items():
        said = panel_words(sentence)
        assert words in said and not FLAG.search(said), said


#: Flags of commands the panel has no control for: a sentence naming one speaks of the command line.
#: The second line: calibrate-rig, library build and export's own flags (their refusals come from those
#: commands; the panel builds rigs from their file and reads a library, never solves one).
CLI_ONLY = {"--every", "--start", "--end", "--fov", "--max-megapixels", "--debug-dir", "--photos",
            "--pair", "--camera", "--cameras", "--names", "--pattern", "--one-camera", "--focus", "--model", "--format",
            # and options of calibrate's the panel has no control for (a lens grid, a bent board, replacing files)
            "--grid", "--focal-mm", "--focal-px", "--sensor-mm", "--board-warp", "--force", "--fix"}


def _string_parts(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.value


def test_every_flag_a_message_can_name_has_the_panels_word_or_is_a_command_lines():
    """Every string in the package's messages with a flag: after panel_words no flag is left but those
    of the command line's own commands (a new message naming --robust gets the panel's words)."""
    from zhang_calib.blender.wording import FLAG, panel_words

    left = set()
    for folder in ("core", "detect", "exchange", "blender"):
        for path in (REPO / "zhang_calib" / folder).rglob("*.py"):
            if path.name == "wording.py":  # the table itself
                continue
            for part in _string_parts(path):
                if FLAG.search(part) and not part.lstrip().startswith(("`", "Args", "Raises")) and "\n" not in part:
                    left |= set(FLAG.findall(panel_words(part)))
    assert left <= CLI_ONLY, sorted(left - CLI_ONLY)


def test_operator_errors_are_reported_in_the_panels_words(addon):
    settings = bpy.context.scene.zhang_calib
    settings.pattern, settings.cols, settings.rows, settings.square = "chessboard", 9, 6, 0.025
    settings.photos.add().filepath = str(SAMPLES / "left01.jpg")
    settings.cols = 7  # no 7 x 6 chessboard in the photo: the error names the panel's pattern settings
    with pytest.raises(RuntimeError, match=r"check the pattern settings \(or Load board\.json\), and look at "
                                           r"the photos with Show Detection") as raised:
        bpy.ops.zhangcalib.detect()
    assert "--" not in str(raised.value)
