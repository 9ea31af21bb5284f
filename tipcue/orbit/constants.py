"""Physical constants of the orbital layer (SI units).

The values are Basilisk's (the simulator the reference paper used), so that orbits, periods and
J2 rates agree with BSK-RL to the digits that matter.
"""

#: Earth's gravitational parameter GM [m^3 / s^2].
MU_EARTH_M3_S2 = 3.986004418e14

#: Earth's equatorial radius [m]; also the radius of the spherical Earth used for ground points.
R_EARTH_M = 6378136.6

#: Earth's second zonal harmonic J2 [-].
J2_EARTH = 1.08262668e-3

#: Earth's rotation rate about the ECI z axis [rad / s] (sidereal).
OMEGA_EARTH_RAD_S = 7.2921159e-5

#: WGS-84 flattening [-] (only for the optional geodetic conversions).
WGS84_FLATTENING = 1.0 / 298.257223563

#: WGS-84 semi-major axis [m].
WGS84_A_M = 6378137.0
