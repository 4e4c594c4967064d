"""Analyses of a tuned loop: exact stationary RMS, frequency views and margins, robustness."""
