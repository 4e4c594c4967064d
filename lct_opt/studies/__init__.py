"""Studies built on the loop, the analyses and the tuner: sweeps, the paper's comparison,
embedded rates and encoders, generated C.
"""
