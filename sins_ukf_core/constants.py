"""Physical constants, in one place (WGS84, NIMA TR8350.2; paper.md "Constants to use")."""

WGS84_A_M = 6378137.0
"""Semi-major axis (equatorial radius), m."""
WGS84_F = 1.0 / 298.257223563
"""Flattening, dimensionless."""
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
"""Semi-minor axis (polar radius), m."""
WGS84_E2 = 6.69437999014e-3
"""First eccentricity squared, dimensionless."""
WGS84_EP2 = WGS84_E2 / (1.0 - WGS84_E2)
"""Second eccentricity squared, dimensionless."""
OMEGA_IE_RAD_S = 7.292115e-5
"""Earth rotation rate about the ECEF z axis, rad/s."""
GM_M3_S2 = 3.986004418e14
"""Earth's gravitational constant (atmosphere included), m^3/s^2."""

GAMMA_EQUATOR_M_S2 = 9.7803253359
"""Normal gravity on the ellipsoid at the equator, m/s^2."""
GAMMA_POLE_M_S2 = 9.8321849378
"""Normal gravity on the ellipsoid at the poles, m/s^2."""
SOMIGLIANA_K = 0.00193185265241
"""Somigliana's constant k = (b gamma_p) / (a gamma_e) - 1, dimensionless."""
GRAVITY_M = OMEGA_IE_RAD_S**2 * WGS84_A_M**2 * WGS84_B_M / GM_M3_S2
"""The ratio m = omega^2 a^2 b / GM used by the normal-gravity height term, dimensionless."""

STANDARD_GRAVITY_M_S2 = 9.80665
"""Conventional g (for converting mg and g figures of datasheets), m/s^2."""
DEG = 0.017453292519943295
"""One degree in radians."""
QUATERNION_NORM_VARIANCE = 1e-12
"""Variance given to the (unphysical) quaternion-norm direction in ``additive`` mode. Here, among
the constants the compiled step compiles in (its cache follows this file's hash), so that
:mod:`sins_ukf_core.mechanization.common` and :mod:`sins_ukf_core.compiled.step` share one copy."""
