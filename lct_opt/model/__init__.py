"""The telescope and its wind: model data, the 7-state azimuth plant, scenarios, wind load.

The first stage of the pipeline; imports nothing of lct_opt but :mod:`lct_opt.io`.
"""
