"""calibrate-rig on the command line, the pairing rule, `--camera NAME` in the commands that read a
calibration, and the single-camera `calibrate` refusing (or warning about) two cameras' photos."""
import contextlib
import io
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.errors import InputError
from zhang_calib.core.io import save_observations
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.rig import two_cameras
from zhang_calib.core.rig.pairing import pair_views
from zhang_calib.core.rig.synthetic import pinhole, rig_scene, webcam_pair
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.types import Observations
from zhang_calib.core.views import PhotoRecord

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "tests" / "data" / "opencv-left"
BOARD = ["--pattern", "chessboard", "--cols", "9", "--rows", "6", "--square", "25mm"]


@dataclass
class Ran:
    returncode: int
    stdout: str
    stderr: str


def cli(*args):
    """The command line, in this process (what `python -m zhang_calib ARGS` runs: cli.main)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return Ran(code, out.getvalue(), err.getvalue())


# ---- pairing ----------------------------------------------------------------------------------------

def test_views_pair_by_the_number_in_their_names():
    pairing = pair_views([("left", ["left01.jpg", "left02.jpg", "left10.jpg"]),
                          ("right", ["right02.jpg", "right01.jpg", "right11.jpg"])])
    assert pairing.instants == [("01", {"left": "left01.jpg", "right": "right01.jpg"}),
                                ("02", {"left": "left02.jpg", "right": "right02.jpg"}),
                                ("10", {"left": "left10.jpg"}), ("11", {"right": "right11.jpg"})]
    # A clip's frames pair by frame number; a folder in the name does not count.
    clips = pair_views([("a", ["a.mp4#0007", "a.mp4#0012"]), ("b", ["cam1/b.mp4#0012"])])
    assert clips.instants == [("0007", {"a": "a.mp4#0007"}), ("0012", {"a": "a.mp4#0012", "b": "cam1/b.mp4#0012"})]


def test_views_pair_by_stem_and_by_timestamp():
    stems = pair_views([("cam0", ["1403636579763555584.png", "x.png"]), ("cam1", ["1403636579763555584.png"])], "stem")
    assert stems.instants[0] == ("1403636579763555584", {"cam0": "1403636579763555584.png",
                                                         "cam1": "1403636579763555584.png"})
    times = pair_views([("cam0", ["1000000000.png", "1050000000.png"]), ("cam1", ["1003000000.png", "1060000000.png"])],
                       "timestamp", max_offset_ms=5.0)
    assert times.instants == [("1000000000", {"cam0": "1000000000.png", "cam1": "1003000000.png"}),
                              ("1050000000", {"cam0": "1050000000.png"}), ("1060000000", {"cam1": "1060000000.png"})]
    assert times.to_json() == {"rule": "timestamp", "max_offset_ms": 5.0}


def test_pairing_refuses_what_it_cannot_key():
    with pytest.raises(InputError, match="camera left's view 'board.jpg' has no number in its name"):
        pair_views([("left", ["board.jpg"]), ("right", ["right1.jpg"])])
    with pytest.raises(InputError, match=r"camera left has two views of one instant \('left7.jpg' and 'a/left07.jpg'\)"):
        pair_views([("left", ["left7.jpg", "a/left07.jpg"]), ("right", ["right7.jpg"])])
    with pytest.raises(InputError, match="unknown pairing rule 'time'"):
        pair_views([("a", ["a1.png"]), ("b", ["b1.png"])], "time")


# ---- the command ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rig_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rig")
    cameras, _ = rig_scene(webcam_pair(), 12, np.random.default_rng(2), noise_px=0.3, pitch=0.04, distance_m=(0.6, 1.2))
    paths = []
    for name, obs in cameras:
        paths.append(folder / f"{name}.json")
        save_observations(obs, paths[-1])
    out = folder / "rig.json"
    proc = cli("calibrate-rig", *paths, "-o", out, "--model", "brown")
    assert proc.returncode == 0, proc.stderr
    return folder, paths, out, proc


def test_calibrate_rig_writes_the_rig_and_says_where_each_camera_sits(rig_files):
    folder, paths, out, proc = rig_files
    data = json.loads(out.read_text())
    assert data["format"] == "zhang_calib.rig/1" and [c["name"] for c in data["cameras"]] == ["left", "right"]
    assert "12 instants (paired by number): 12 seen by left and right" in proc.stdout
    assert "right from left: baseline 1" in proc.stdout and "epipolar RMS left-right" in proc.stdout
    assert f"wrote {out}" in proc.stdout


def test_every_command_that_reads_a_calibration_takes_a_rig_camera(rig_files, tmp_path):
    folder, paths, out, _ = rig_files
    proc = cli("stmap", out, "--direction", "undistort", "-o", tmp_path / "u.exr")
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"error: {out} is a rig of 2 cameras (left, right); choose one with --camera NAME, "
                                   "e.g. --camera left")
    assert cli("stmap", out, "--camera", "right", "--direction", "undistort", "-o", tmp_path / "u.exr").returncode == 0
    proc = cli("export", out, "--camera", "middle", "-o", tmp_path / "m.json")
    assert proc.returncode == 2 and "has no camera 'middle'; its cameras are left, right" in proc.stderr
    proc = cli("export", out, "--camera", "right", "-o", tmp_path / "right.json")
    assert proc.returncode == 0, proc.stderr
    right = json.loads((tmp_path / "right.json").read_text())
    assert right["format"] == "zhang_calib.calibration/1"
    assert right["K"] == json.loads(out.read_text())["cameras"][1]["K"]
    assert cli("report", out, "--camera", "left", "-o", tmp_path / "report").returncode == 0
    proc = cli("export", paths[0], "--camera", "left", "-o", tmp_path / "x.json")
    assert proc.returncode == 2 and "chooses a camera of a rig file" in proc.stderr
    proc = cli("export", out, "-o", tmp_path / "stereo.yaml")
    assert proc.returncode == 0 and "(opencv-yaml)" in proc.stdout


def test_calibrate_rig_refuses_bad_inputs_with_one_line(rig_files, tmp_path):
    folder, paths, out, _ = rig_files
    cases = [
        (["calibrate-rig", paths[0], "-o", tmp_path / "r.json"], "a rig needs two cameras or more"),
        (["calibrate-rig", paths[0], paths[0], "-o", tmp_path / "r.json"], "two cameras would be called 'left'"),
        (["calibrate-rig", *paths, "--names", "a", "-o", tmp_path / "r.json"], "--names gives 1 name(s) for 2 cameras"),
        (["calibrate-rig", *paths, "--camera-model", "middle=fisheye", "-o", tmp_path / "r.json"],
         "--camera-model takes NAME=MODEL with NAME one of left, right"),
        (["calibrate-rig", *paths, "--square", "25mm", "-o", tmp_path / "r.json"],
         "--square only apply to detecting photos"),
        (["calibrate-rig", SAMPLE, SAMPLE, "--names", "a,b", "--pattern", "chessboard", "--cols", "9", "--rows", "6",
          "-o", tmp_path / "r.json"], "a rig's baselines are measured in the board's units: give the square's size"),
        (["calibrate-rig", *paths, "-o", paths[0]], "is also an input"),
    ]
    for args, message in cases:
        proc = cli(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert proc.stderr.startswith("error: ") and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def test_a_lens_grid_is_calibrate_s_alone(rig_files, tmp_path):
    """A lens grid is one camera's straight-on shots of a chart: calibrate-rig, blend and library build take
    no --grid (nor its --focal-mm, which only calibrate turns into pixels)."""
    _, paths, _, _ = rig_files
    for args in (["calibrate-rig", *paths, "--grid", "-o", tmp_path / "r.json"],
                 ["library", "build", f"{paths[0]}@focal=35mm", "--focal-mm", "35", "-o", tmp_path / "l.json"]):
        proc = cli(*args)
        assert proc.returncode == 2 and "unrecognized arguments: --" in proc.stderr, proc.stderr


@pytest.mark.slow
def test_calibrate_rig_detects_each_cameras_photos(tmp_path):
    # The sample photos twice, as two "cameras" at one place: the rig finds them at the identity.
    for name in ("cam_a", "cam_b"):
        shutil.copytree(SAMPLE, tmp_path / name)
    proc = cli("calibrate-rig", tmp_path / "cam_a", tmp_path / "cam_b", *BOARD, "--model", "brown",
               "-o", tmp_path / "rig.json")
    assert proc.returncode == 0, proc.stderr
    assert "camera cam_a:" in proc.stdout and "12 instants (paired by number): 12 seen by cam_a and cam_b" in proc.stdout
    data = json.loads((tmp_path / "rig.json").read_text())
    assert np.abs(data["cameras"][1]["tvec"]).max() < 1e-6 and np.abs(data["cameras"][1]["rvec"]).max() < 1e-6


# ---- one camera's calibrate, given two ----------------------------------------------------------------

def test_calibrate_refuses_two_cameras_folders(tmp_path):
    for name, photos in (("left", sorted(SAMPLE.glob("left0*.jpg"))[:6]), ("right", sorted(SAMPLE.glob("left*.jpg"))[6:])):
        (tmp_path / name).mkdir()
        for photo in photos:
            shutil.copy(photo, tmp_path / name)
    proc = cli("calibrate", tmp_path / "left", tmp_path / "right", *BOARD, "-o", tmp_path / "c.json")
    assert proc.returncode == 2 and not (tmp_path / "c.json").exists()
    assert "look like the folders of 2 cameras" in proc.stderr and "calibrate-rig" in proc.stderr
    proc = cli("calibrate", tmp_path / "left", tmp_path / "right", *BOARD, "-o", tmp_path / "c.json", "--one-camera",
               "--model", "brown")
    assert proc.returncode == 0, proc.stderr


def test_photos_named_like_two_cameras_in_one_folder_are_refused(tmp_path):
    for i, photo in enumerate(sorted(SAMPLE.glob("*.jpg"))[:4]):
        shutil.copy(photo, tmp_path / f"{'left' if i % 2 else 'right'}{i:02d}.jpg")
    with pytest.raises(InputError, match=r"named like 2 cameras' \(left\*, right\*\)"):
        two_cameras.check_names([tmp_path])
    two_cameras.check_names([SAMPLE])  # one camera's photos: nothing to say


def test_folders_of_different_sizes_are_two_cameras():
    records = [PhotoRecord(f"a{i}.jpg", f"/x/a/a{i}.jpg", "DETECTED", image_size=(640, 480)) for i in range(3)]
    records += [PhotoRecord(f"b{i}.jpg", f"/x/b/b{i}.jpg", "WRONG_SIZE", image_size=(1280, 720)) for i in range(3)]
    with pytest.raises(InputError, match=r"one per folder \(/x/a/ 640 x 480, /x/b/ 1280 x 720\): that is 2 cameras"):
        two_cameras.check_sizes(records)
    turned = records[:3] + [PhotoRecord(f"b{i}.jpg", f"/x/b/b{i}.jpg", "WRONG_SIZE", image_size=(480, 640)) for i in range(3)]
    two_cameras.check_sizes(turned)  # one camera held upright too


def test_two_lenses_in_one_calibration_are_warned_about():
    truth = [pinhole("a", image_size=(640, 480), f=500.0),
             pinhole("b", image_size=(640, 480), f=500.0, rvec=(0, -0.05, 0), tvec=(-0.1, 0, 0))]
    truth[1].K[0, 2] += 12.0  # another lens: its principal point 12 px to the right
    cameras, _ = rig_scene(truth, 10, np.random.default_rng(9), noise_px=0.2, pitch=0.04, distance_m=(0.6, 1.0))
    views = [v for _, obs in cameras for v in obs.views]
    photos = {v.name: f"/shoot/{v.name[0]}/{v.name}" for v in views}
    obs = Observations((640, 480), cameras[0][1].board, views, photos)
    options = CalibrationOptions(model="brown")
    warning = two_cameras.split_warning(obs, calibrate(obs, options), lambda subset: calibrate(subset, options))
    assert warning is not None and "look like two cameras: calibrated apart, their cx is" in warning
    one = Observations((640, 480), cameras[0][1].board, cameras[0][1].views, photos)
    assert two_cameras.split_warning(one, calibrate(one, options), lambda s: calibrate(s, options)) is None


def test_rig_exports_replace_only_their_own_files(rig_files, tmp_path):
    """Each rig format written twice: the second run replaces our files without --force; a file of
    another writer where one would go is refused by name, before anything is written, unless --force."""
    folder, paths, out, _ = rig_files
    targets = {"json": tmp_path / "copy.json", "opencv-yaml": tmp_path / "stereo.yaml", "nuke": tmp_path / "rig.nk",
               "colmap": tmp_path / "sparse", "rectify-maps": tmp_path / "maps"}
    for fmt, target in targets.items():
        for _ in range(2):
            proc = cli("export", out, "--format", fmt, "-o", target)
            assert proc.returncode == 0, (fmt, proc.stderr)
    foreign = tmp_path / "theirs"
    foreign.mkdir()
    (foreign / "stereo.yaml").write_text("%YAML:1.0\n---\nM1: !!opencv-matrix\n")
    (foreign / "rigs.txt").write_text("# Rig calib list with one line of data per calib:\n1 2 CAMERA 1\n")
    refusals = [
        (["--format", "opencv-yaml", "-o", foreign / "stereo.yaml"], "theirs/stereo.yaml exists and is not a file "
         "zhang_calib wrote; pass --force to replace it with an OpenCV stereo calibration file"),
        (["--format", "rectify-maps", "-o", foreign], "theirs/stereo.yaml exists and is not a file zhang_calib wrote"),
        (["--format", "colmap", "-o", foreign], "theirs/rigs.txt holds a COLMAP text model file and zhang_calib did "
         "not write it"),
    ]
    before = {p.name: p.read_bytes() for p in foreign.iterdir()}
    for args, message in refusals:
        proc = cli("export", out, *args)
        assert proc.returncode == 2 and message in proc.stderr, (args, proc.stderr)
        assert {p.name: p.read_bytes() for p in foreign.iterdir()} == before
    proc = cli("export", out, "--format", "colmap", "-o", foreign, "--force")
    assert proc.returncode == 0, proc.stderr
    assert (foreign / "rigs.txt").read_text() != before["rigs.txt"].decode()


# ---- a rig's clips ---------------------------------------------------------------------------------

def _rig_clips(folder: Path, frames: int = 36):
    """Two cameras 150 mm apart filming one board: folders of numbered PNG frames (frame N of both is
    one instant). The board drifts left to right, so the left camera alone sees it in the first frames
    and the right camera alone in the last; returns the folders and the true baseline (m)."""
    import cv2

    from zhang_calib.core.patterns import BoardSpec
    from zhang_calib.detect.synthetic import add_noise, pose_homography, render_view
    from zhang_calib.targets import render_pattern

    spec = BoardSpec("chessboard", 9, 6, "25mm")
    K = np.array([[620.0, 0, 319.5], [0, 620.0, 239.5], [0, 0, 1]])
    baseline = 0.15
    image, ppm, origin = render_pattern(spec, 40)
    centre = spec.object_points().mean(axis=0)
    rng = np.random.default_rng(11)
    left, right = folder / "left", folder / "right"
    left.mkdir()
    right.mkdir()
    for n in range(frames):
        R, _ = cv2.Rodrigues(np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3)]))
        where = np.array([-0.35 + 0.85 * n / (frames - 1), rng.uniform(-0.08, 0.08), rng.uniform(0.55, 0.8)])
        t = where - R @ np.array([centre[0], centre[1], 0.0])
        rvec = cv2.Rodrigues(R)[0].ravel()
        for camera, shift in ((left, 0.0), (right, -baseline)):
            H = pose_homography(K, rvec, t + np.array([shift, 0.0, 0.0]))
            photo = add_noise(render_view(image, ppm, origin, H, (640, 480)), 1.5, seed=n)
            cv2.imwrite(str(camera / f"{n:04d}.png"), photo)
    return left, right, baseline


@pytest.mark.slow
def test_a_rigs_clips_choose_their_frames_together(tmp_path):
    """Each camera's frames are chosen from the instants the other camera saw too (and a frame one camera
    chose is used by the other where it sees the board): every chosen frame ties the rig, and the baseline
    is the truth's. Chosen camera by camera, the left camera would take frames the right one never saw."""
    left, right, baseline = _rig_clips(tmp_path)
    out = tmp_path / "rig.json"
    ran = cli("calibrate-rig", f"{left}/####.png", f"{right}/####.png", *BOARD, "--max-frames", "8",
              "--model", "radial2", "-o", out)
    assert ran.returncode == 0, ran.stderr
    assert "not chosen: no other camera saw the board at this frame" in ran.stdout
    rig = json.loads(out.read_text())
    views = {c["name"]: {Path(v["name"]).name.split("#")[-1] for v in c["views"]} for c in rig["cameras"]}
    assert views["left"] == views["right"] and len(views["left"]) >= 5, views
    right_camera = rig["cameras"][1]
    assert right_camera["baseline_mm"] == pytest.approx(1000 * baseline, abs=3 * right_camera["baseline_std_mm"] + 0.5)


def test_frames_one_camera_chose_are_used_by_the_others_that_saw_the_board(monkeypatch):
    """The union rule of detect/rig_clips.py on its own: camera a chose frames 1 and 2, camera b frame 3;
    b saw 1 (sharply) and 2 (blurred), a saw 3. Both use 1 and 3; b not its blurred 2."""
    from zhang_calib.detect import rig_clips
    from zhang_calib.detect.frame_choice import CHOSEN
    from zhang_calib.core.views import BLURRED, NOT_CHOSEN

    own = [{1: (CHOSEN, "a's"), 2: (CHOSEN, "a's"), 3: (NOT_CHOSEN, "a did not")},
           {1: (NOT_CHOSEN, "b did not"), 2: (BLURRED, "blurred"), 3: (CHOSEN, "b's")}]
    joint = rig_clips.joint_verdicts(own, [[1, 2, 3], [1, 2, 3]], ["a", "b"])
    assert [status for status, _ in joint[0]] == [CHOSEN, CHOSEN, CHOSEN]
    assert joint[0][2] == (CHOSEN, "chosen with camera b: an instant both saw")
    assert [status for status, _ in joint[1]] == [CHOSEN, BLURRED, CHOSEN]
    assert joint[1][0] == (CHOSEN, "chosen with camera a: an instant both saw")


def test_a_rig_clip_without_the_board_is_refused_by_name(tmp_path):
    import cv2

    from video_clips import noise_frames

    for camera in ("left", "right"):
        (tmp_path / camera).mkdir()
        for n, frame in enumerate(noise_frames(4, seed=len(camera))):
            cv2.imwrite(str(tmp_path / camera / f"{n:04d}.png"), frame)
    out = tmp_path / "rig.json"
    ran = cli("calibrate-rig", f"{tmp_path}/left/####.png", f"{tmp_path}/right/####.png", *BOARD, "-o", out)
    assert ran.returncode == 2 and not out.exists()
    assert ran.stderr.strip().splitlines()[-1] == (
        "error: the chessboard 9 x 6 inner corners, square 25 mm was not found in left/####.png (0 full detections "
        "and 3 quick looks in the 4 frames read); check the pattern options (or --board)")
