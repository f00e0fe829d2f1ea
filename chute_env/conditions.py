"""Per-episode conditions of MarsParachute-v0 and the distributions they are drawn from.

The record (:class:`Conditions`, its dict form and the suite-file schema) lives in
:mod:`chute_env.record`, the distributions (:class:`Randomization`, :data:`PRESETS`,
:func:`draw_conditions`) in :mod:`chute_env.distributions`.
"""

# The public place of both: users, agents, eval and the tests import these names from here.
from chute_env.distributions import (  # noqa: F401
    CALM,
    FLIGHT_HARDWARE,
    FLIGHT_SETTINGS,
    FLIGHT_V2_SETTINGS,
    FLIGHT_V2_VEHICLE,
    OUTSIDE_FIELDS,
    PRESETS,
    ROUND_OFF,
    STANDARD_DISPERSION,
    Delivery,
    DispersionSpread,
    HardwareSpread,
    NavigationSpread,
    Randomization,
    VerticalWindSpread,
    draw_conditions,
    resolve_randomization,
)
from chute_env.record import (  # noqa: F401
    DISPERSION_KEYS,
    DRYDEN_KEYS,
    GUST_KEYS,
    KEYS,
    NAVIGATION_KEYS,
    NONE,
    NULLABLE,
    PRIOR_ERROR_LIMIT_M,
    RANGES,
    SHEAR_DEPTH_M,
    SHEAR_LIMIT_M_S_PER_KM,
    SINE_KEYS,
    THRUSTER_KEYS,
    TURBULENCE_KINDS,
    VERTICAL_WIND_KEYS,
    Conditions,
    json_schema,
)
