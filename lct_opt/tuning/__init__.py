"""Tuning the DOB-CPC gains: specs, objectives, optimisers, runs, gain-set files, calibration."""
