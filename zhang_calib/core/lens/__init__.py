"""The lens: pinhole intrinsics and the distortion families (polynomial, fisheye, division), their
inverses, projection with its Jacobians, and the observed region. `distortion.MODELS` is the one
registry of models that every other part reads."""
