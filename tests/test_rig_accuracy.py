"""A stereo pair 0.5 m apart shot richly (core/rig/synthetic.RICH_SHOOT: 27 x 19 corners of 28 mm, tilted
up to 60 degrees, anywhere in the frame, every other instant midway between the cameras, 300 instants) is
found within 0.05 degrees and 0.5 mm of its true relative pose, and says so: its stated standard
deviations are at most 0.02 degrees and 0.2 mm, so such a draw misses the goal only past 2.5 sigma.
"""
import numpy as np

from zhang_calib.core.options import CalibrationOptions
from zhang_calib.core.rig.synthetic import RICH_INSTANTS, RICH_SHOOT, pinhole, relative_error, rig_scene
from zhang_calib.core.rotation import matrix_to_rodrigues
from zhang_calib.core.solve.rig import calibrate_rig


def test_a_richly_shot_pair_is_found_to_a_twentieth_of_a_degree_and_half_a_millimetre():
    yaw = np.radians(-12.0)  # the right camera 0.5 m along x, toed in by 6 degrees against the left one's 6
    R = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    truth = [pinhole("left"), pinhole("right", rvec=matrix_to_rodrigues(R), tvec=-R @ np.array([0.5, 0.0, 0.0]))]
    cameras, _ = rig_scene(truth, RICH_INSTANTS, np.random.default_rng(2027), noise_px=0.3, **RICH_SHOOT)
    rig = calibrate_rig(cameras, CalibrationOptions(model="brown"))
    right = rig.cameras[1]
    rotation_deg, translation_m = relative_error(right.rvec, right.tvec, truth[1])
    assert rotation_deg < 0.05
    assert 1000 * translation_m < 0.5
    assert np.degrees(np.linalg.norm(right.pose_std[:3])) < 0.02
    assert 1000 * np.linalg.norm(right.pose_std[3:]) < 0.2
