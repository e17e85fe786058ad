"""Zhang's method in the paper's order: homographies (homography.py), the closed form from V b = 0
(closed_form.py), the linear distortion estimate (distortion_estimate.py) and the maximum-likelihood
refinement (refine.py); the fisheye's start (fisheye_init.py); one model's pipeline of stages
(stages.py) and the entry point `calibrate()` (calibrate.py)."""
