"""lct-opt: optimal control and tuning for the LCT azimuth pointing loop."""
