"""How far to trust a calibration: standard deviations (uncertainty.py), wrong corners (outliers.py),
the projection uncertainty, coverage and trusted region (quality.py), the choice among models
(model_choice.py) and what to shoot next (advice.py)."""
