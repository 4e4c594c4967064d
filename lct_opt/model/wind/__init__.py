"""The wind model (seed §4.1): spectrum, gust filter, realisations, torque and records.

A package face: each module owns one part; this lists the public names.
"""

from lct_opt.model.wind.filter import (
    DavenportFilter,
    DiscreteGustFilter,
    davenport_filter,
    discretize_filter,
)
from lct_opt.model.wind.realization import (
    EXPECTED_AMPLITUDE_SAMPLES,
    EXPECTED_AMPLITUDE_SEED,
    AmplitudeEstimate,
    WindRealization,
    expected_gust_amplitude,
    gust_amplitude,
    gust_batch,
    gust_realization,
    realize,
    realize_batch,
    run_rng,
)
from lct_opt.model.wind.record import (
    SPEED_COLUMNS,
    TIME_COLUMNS,
    TORQUE_COLUMNS,
    WindRecord,
    load_wind_record,
    record_torque,
    resample_record,
)
from lct_opt.model.wind.spectrum import (
    DAVENPORT_FIT,
    FIT_ERROR_BOUND_DB,
    FIT_ERROR_BOUND_WIDE_DB,
    FIT_ORDER,
    NORMALIZED_FIT_RANGE,
    DavenportFit,
    FitError,
    davenport_band_variance,
    davenport_psd,
    refit_davenport,
)
from lct_opt.model.wind.torque import wind_torque

__all__ = [
    "DAVENPORT_FIT",
    "EXPECTED_AMPLITUDE_SAMPLES",
    "EXPECTED_AMPLITUDE_SEED",
    "FIT_ERROR_BOUND_DB",
    "FIT_ERROR_BOUND_WIDE_DB",
    "FIT_ORDER",
    "NORMALIZED_FIT_RANGE",
    "SPEED_COLUMNS",
    "TIME_COLUMNS",
    "TORQUE_COLUMNS",
    "AmplitudeEstimate",
    "DavenportFilter",
    "DavenportFit",
    "DiscreteGustFilter",
    "FitError",
    "WindRealization",
    "WindRecord",
    "davenport_band_variance",
    "davenport_filter",
    "davenport_psd",
    "discretize_filter",
    "expected_gust_amplitude",
    "gust_amplitude",
    "gust_batch",
    "gust_realization",
    "load_wind_record",
    "realize",
    "realize_batch",
    "record_torque",
    "refit_davenport",
    "resample_record",
    "run_rng",
    "wind_torque",
]
