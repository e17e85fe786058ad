"""Rigs: cameras fixed to each other and calibrated together. The record (record.py: Rig, RigCamera,
Instant), which views were taken at one instant (pairing.py), the rig file (rig_file.py) and the
check that refuses to merge two cameras into one calibration (two_cameras.py). The joint solve is
core/solve/rig.py."""
