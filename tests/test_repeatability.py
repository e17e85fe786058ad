"""The split-half check (core/trust/repeatability.py) and how it is shown: quiet on clean views, a
warning with its causes and the reshoot advice when the halves of one shoot disagree, the sample
photos' figures as docs/theory.md quotes them, and the words in the summary, the report page and the
command line."""
from pathlib import Path

import numpy as np
import pytest

from zhang_calib.cli import main
from zhang_calib.core.io import load_calibration
from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.patterns import BoardSpec
from zhang_calib.core.solve.calibrate import calibrate
from zhang_calib.core.synthetic import correlated_scene, random_scene
from zhang_calib.core.trust import repeatability
from zhang_calib.core.types import Observations, View
from zhang_calib.exchange import repeatability as words
from zhang_calib.exchange.summary import summary_text

ROOT = Path(__file__).resolve().parents[1]
LEFT = ROOT / "tests" / "data" / "opencv-left"


@pytest.fixture(scope="module")
def sample_observations():
    from zhang_calib.detect import detect_photos

    return detect_photos([LEFT], BoardSpec("chessboard", 9, 6, "25mm"), workers=1).observations


def test_the_halves_are_every_other_view():
    first, second = repeatability.split_halves(7)
    assert first.tolist() == [0, 2, 4, 6] and second.tolist() == [1, 3, 5]
    first, second = repeatability.split_halves(1000)
    assert len(first) + len(second) == repeatability.MAX_VIEWS and first[0] == 0 and max(second[-1], first[-1]) == 999


def test_clean_views_repeat_as_stated():
    obs, _, _ = random_scene(20, 9, 6, np.random.default_rng(5), noise_px=0.2)
    check = calibrate(obs, CalibrationOptions(model="brown")).quality["repeatability"]
    assert check["note"] == "" and not check["warning"]
    assert check["views"] == [[v.name for v in obs.views[0::2]], [v.name for v in obs.views[1::2]]]
    assert check["ratio"] < check["projection"]["chance_ratio"]
    assert all(row["sigmas"] < 3 for row in check["parameters"])
    assert {row["name"] for row in check["parameters"]} == {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"}


def test_the_halves_stop_where_a_refinement_to_the_last_bit_would_leave_them(monkeypatch):
    # The halves stop when the next Gauss-Newton step would gain less than HALF_PREDICTED of the cost;
    # run on without that rule (to a measured decrease of 1e-15) the figures move by far less than
    # 1e-3 of a sigma.
    obs, _, _ = random_scene(40, 9, 6, np.random.default_rng(11), noise_px=0.2)
    options = CalibrationOptions(model="brown")
    options.split_half = False
    cal = calibrate(obs, options)
    stopped = repeatability.split_half(obs, cal)
    monkeypatch.setattr(repeatability, "HALF_PREDICTED", None)
    monkeypatch.setattr(repeatability, "HALF_TOLERANCE", 1e-15)
    full = repeatability.split_half(obs, cal)
    for a, b in zip(stopped["parameters"], full["parameters"]):
        assert abs(a["sigmas"] - b["sigmas"]) < 1e-4 and abs(a["difference"] - b["difference"]) < 1e-4 * a["sigma"]
    assert stopped["ratio"] == pytest.approx(full["ratio"], rel=1e-4)


def test_the_halves_start_from_the_full_fits_linearisation_with_the_same_figures(monkeypatch):
    # calibrate() hands the check its final refinement; the halves take their start from its blocks
    # where they are of the same points, parameters and weights, and find what they find without it.
    obs, _, _ = random_scene(24, 9, 6, np.random.default_rng(12), noise_px=0.2)
    starts = []
    original = repeatability._start_from
    monkeypatch.setattr(repeatability, "_start_from", lambda *a: starts.append(original(*a)) or starts[-1])
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    assert len(starts) == 2 and all(start is not None for start in starts)
    again = repeatability.split_half(obs, cal)  # no refinement at hand: measured afresh
    assert starts[2:] == [None, None]
    for a, b in zip(cal.quality["repeatability"]["parameters"], again["parameters"]):
        assert a["halves"] == pytest.approx(b["halves"], rel=1e-12) and a["sigma"] == pytest.approx(b["sigma"], rel=1e-12)
    assert cal.quality["repeatability"]["ratio"] == pytest.approx(again["ratio"], rel=1e-12)


def test_the_halves_weigh_each_point_as_the_full_calibration_does():
    # A fifth of the corners blurred: detected to 3 px, and that far off. The full calibration weighs
    # them down (point_weights.py); each half must too, or it compares a lens those corners pull many
    # sigmas away with the stated one. Reference: the half's photos calibrated on their own.
    rng = np.random.default_rng(7)
    obs, _, _ = random_scene(16, 9, 6, rng, noise_px=0.1)
    views = []
    for v in obs.views:
        blurred = rng.random(len(v.point_ids)) < 0.2
        points = v.image_points + blurred[:, None] * rng.normal(0.0, 3.0, v.image_points.shape)
        views.append(View(v.name, points, v.point_ids, np.where(blurred, 3.0, 0.1)))
    obs = Observations(obs.image_size, obs.board, views)
    cal = calibrate(obs, CalibrationOptions(model="brown"))
    assert cal.quality["corner_noise"]["weighted"]
    rows = cal.quality["repeatability"]["parameters"]
    for k, half in enumerate(repeatability.split_halves(len(views))):
        alone = calibrate(Observations(obs.image_size, obs.board, [views[i] for i in half]),
                          CalibrationOptions(model="brown", split_half=False))
        for row in rows:
            name = row["name"]
            value = alone.distortion[name] if name in alone.distortion else getattr(alone, name)
            assert abs(row["halves"][k] - value) < 1e-3 * alone.std[name], name


def test_the_predicted_decrease_is_what_a_gauss_newton_step_gains_near_the_solution():
    from zhang_calib.core.lens.camera_model import global_vector
    from zhang_calib.core.lens.distortion import full_vector
    from zhang_calib.core.solve import refine, stages

    obs, _, _ = random_scene(12, 9, 6, np.random.default_rng(3), noise_px=0.2)
    options = CalibrationOptions(model="brown")
    options.split_half = False
    cal = calibrate(obs, options)
    problem = stages.prepare(obs, options)
    g = global_vector(np.asarray(cal.K, float), full_vector(cal.model, cal.distortion))
    g[0] *= 1.0005  # a little off the solution
    poses = np.array([np.concatenate([v.rvec, v.tvec]) for v in cal.views])
    param = refine.make_parametrisation(g, problem.free_names, tie_aspect=False)
    sqrt_w = np.sqrt(problem.pts.valid.astype(float))
    cost, _, stack = refine._linearised(g, poses, problem.pts, param, sqrt_w)
    U, e_c, W, V, e_v = refine._summed(refine._blocks(stack))
    predicted = refine.predicted_decrease(U, e_c, W, V, e_v)
    step = refine.damped_step(U, e_c, W, V, e_v, 1e-16, cost, lambda dc, dv: (None, refine._linearised(
        param.globals(param.free_values(g) + dc), poses + dv, problem.pts, param, sqrt_w)[0]), 0.0)
    assert 0 < predicted and cost - step.cost == pytest.approx(predicted, rel=0.05)


@pytest.mark.slow
def test_the_views_own_disagreement_is_what_makes_a_moved_board_repeat_as_stated():
    # A board that moved during each photo, 10 shoots of 20 photos. One shoot's ratio is about one
    # chi-square draw, so the test is on the RMS over the shoots (1 when the stated std are right): by
    # pixel noise alone the halves are more than twice as far apart as the views' std say, and those
    # hold them (not above 1.3; ten draws leave the RMS uncertain by about a quarter).
    rng = np.random.default_rng(2)
    checks = [calibrate(correlated_scene(20, 9, 6, rng, "moved board", 0.0005)[0],
                        CalibrationOptions(model="brown")).quality["repeatability"] for _ in range(10)]
    noise_only = np.sqrt(np.mean([c["projection"]["ratio_pixel_noise"] ** 2 for c in checks]))
    stated = np.sqrt(np.mean([c["ratio"] ** 2 for c in checks]))
    assert noise_only > 2 * stated and stated < 1.3, (noise_only, stated)
    assert sum(c["warning"] for c in checks) <= 1


def zoomed_between_photos(n: int = 40):
    """`n` photos whose focal length alternates by 1% (a zoom ring knocked, or a focus that breathes)."""
    W, H = 1280, 960
    K = np.array([[1000.0, 0, W / 2 + 7.3], [0, 1002.0, H / 2 - 4.1], [0, 0, 1]])
    zoomed = K.copy()
    zoomed[:2, :2] *= 1.01
    a, _, _ = random_scene(n // 2, 9, 6, np.random.default_rng(1), K=K)
    b, _, _ = random_scene(n // 2, 9, 6, np.random.default_rng(2), K=zoomed)
    views = [View(f"photo{i:02d}.jpg", v.image_points, v.point_ids)
             for i, v in enumerate(v for pair in zip(a.views, b.views) for v in pair)]
    return Observations(a.image_size, a.board, views)


def test_a_lens_that_changed_between_photos_is_a_warning_with_causes_and_the_reshoot_advice():
    # The views disagree, and the std say so; yet the even and the odd photos (each one focal length)
    # differ by more than even those allow: the halves catch what no average over views can.
    cal = calibrate(zoomed_between_photos(), CalibrationOptions(model="brown"))
    check = cal.quality["repeatability"]
    assert cal.quality["view_agreement"]["reported"] == "views"
    assert check["warning"] and check["ratio"] > check["projection"]["chance_ratio"]
    assert check["worst"]["name"] in ("fx", "fy") and check["worst"]["sigmas"] > 3
    warning = next(w for w in cal.warnings if w.startswith("the even and the odd photos, calibrated apart"))
    assert "the lens is less certain than stated" in warning and "a focus or zoom that changed" in warning
    assert cal.quality["advice"][-1] == repeatability.RESHOOT
    kind, text = words.repeatability_line(check)
    assert kind == words.WARNING and "less certain than stated" in text
    assert "WARNING: the even and the odd photos" in summary_text(cal)


def test_too_few_views_are_not_halved():
    obs, _, _ = random_scene(7, 9, 6, np.random.default_rng(5), noise_px=0.2)
    cal = calibrate(obs, CalibrationOptions(model="radial2"))
    check = cal.quality["repeatability"]
    assert check["note"] == "7 views are too few to calibrate each half apart (at least 8)"
    assert not check["warning"] and check["parameters"] == []
    assert words.repeatability_line(check) == (words.NOTE, f"repeatability not checked: {check['note']}")


def test_the_check_can_be_skipped():
    obs, _, _ = random_scene(10, 9, 6, np.random.default_rng(5), noise_px=0.2)
    cal = calibrate(obs, CalibrationOptions(model="radial2", split_half=False))
    assert "repeatability" not in cal.quality


def test_the_sample_photos_figures_are_those_the_theory_page_quotes(sample_observations):
    # OpenCV's 12 sample photos: their views disagree 2.6-3.5 times more than pixel noise explains,
    # and with those std the halves repeat as stated (radial2, auto's choice); the brown halves too.
    page = " ".join((ROOT / "docs" / "theory.md").read_text().split())
    for model in ("radial2", "brown"):
        cal = calibrate(sample_observations, CalibrationOptions(model=model))
        check, agreement = cal.quality["repeatability"], cal.quality["view_agreement"]
        quoted = (f"| {model} | {max(agreement['times'].values()):.1f} | {check['projection']['median_px']:.2f} px "
                  f"| {check['projection']['predicted_median_px']:.2f} px | {check['ratio']:.1f} "
                  f"| {check['projection']['ratio_pixel_noise']:.1f} | {check['worst']['name']} "
                  f"{check['worst']['sigmas']:.1f} |")
        assert quoted in page, quoted
        assert not check["warning"]


def test_the_words_reach_the_summary_the_report_and_the_command_line(tmp_path, capsys):
    obs, _, _ = correlated_scene(12, 9, 6, np.random.default_rng(4), "moved board", 0.0005)
    from zhang_calib.core.io import save_observations

    save_observations(obs, tmp_path / "obs.json")
    assert main(["calibrate", str(tmp_path / "obs.json"), "--model", "brown", "-o", str(tmp_path / "cal.json")]) == 0
    printed = capsys.readouterr()
    cal = load_calibration(tmp_path / "cal.json")
    assert cal.quality["repeatability"]["ratio"] > 0 and cal.quality["view_agreement"]["widened"]
    assert "how sure:" in printed.out and "standard deviations from how far the 12 photos disagree" in printed.out
    assert "the even and the odd photos, calibrated apart, give lenses" in printed.out
    assert "warning: the photos disagree with each other" in printed.err
    from zhang_calib.exchange.report import write_report

    page = write_report(cal, tmp_path / "report").read_text()
    assert "<h2>How sure</h2>" in page and "<th>even photos</th>" in page
    assert main(["calibrate", str(tmp_path / "obs.json"), "--model", "brown", "--no-split-half",
                 "-o", str(tmp_path / "quick.json")]) == 0
    assert "repeatability" not in load_calibration(tmp_path / "quick.json").quality
    assert "the even and the odd photos" not in capsys.readouterr().out


def test_no_sentence_holds_a_nan_or_an_inf():
    # A noise-free half has no sigma to divide by: no worst parameter, no ratio, and "-" in the table.
    row = {"name": "fx", "halves": [500.0, 500.0], "difference": 0.0, "sigma": 0.0, "sigmas": None,
           "sigmas_pixel_noise": None}
    quality = {"view_agreement": {"views": 0, "note": "5 views are too few to compare (at least 6)"},
               "repeatability": {"note": "", "warning": False, "projection": None, "worst": None, "parameters": [row]}}
    texts = [text for _, text in words.lines(quality)] + [words.report_html(quality)]
    for text in texts:
        assert "nan" not in text.lower() and "inf" not in text.lower(), text
    assert "<td>-</td>" in texts[-1]


PUBLIC_SETS = {"gesma-webcam": 0.5, "udacity-camera-cal": 2.5}  # the worst intrinsic, as docs/theory.md quotes


@pytest.mark.slow
@pytest.mark.parametrize("name", list(PUBLIC_SETS))
def test_public_photo_sets_repeat_as_stated_when_halved_as_a_user_would(name):
    # The even and the odd photos each calibrated with the default options (auto chooses each half's
    # model), as docs/theory.md's table: every intrinsic within 3 of the halves' combined reported
    # sigmas, and their aligned projection difference within 2 times what their covariances predict;
    # by pixel noise alone the Udacity halves were 5.3 sigmas and 4.7 times apart.
    from zhang_calib.core.io import load_observations
    from zhang_calib.core.lens.camera_model import GLOBAL_NAMES, global_vector
    from zhang_calib.core.lens.distortion import full_vector

    obs = load_observations(ROOT / "tests" / "data" / name / "observations.json")
    halves = [Observations(obs.image_size, obs.board, [obs.views[i] for i in h])
              for h in repeatability.split_halves(len(obs.views))]
    cals = [calibrate(h, CalibrationOptions(split_half=False)) for h in halves]
    worst = max(abs(getattr(cals[0], n) - getattr(cals[1], n)) / np.hypot(cals[0].std[n], cals[1].std[n])
                for n in ("fx", "fy", "cx", "cy"))
    assert worst < 3 and f"{worst:.1f}" == f"{PUBLIC_SETS[name]:.1f}", worst

    def covariance(cal):
        block = cal.quality["covariance"]
        matrix = np.zeros((len(GLOBAL_NAMES),) * 2)
        index = [GLOBAL_NAMES.index(n) for n in block["names"]]
        matrix[np.ix_(index, index)] = block["matrix"]
        return matrix

    lenses = [(global_vector(np.asarray(c.K, float), full_vector(c.model, c.distortion)), c.model, covariance(c),
               covariance(c)) for c in cals]
    corners = [np.concatenate([v.image_points for v in h.views]) for h in halves]
    full = calibrate(obs)
    assert repeatability.projection_difference(full, corners, lenses)["ratio"] < 2
    # The full set's own check agrees, without a warning.
    assert not full.quality["repeatability"]["warning"] and full.quality["view_agreement"]["reported"] == "views"
