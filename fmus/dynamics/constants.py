"""Physical constants of the plant model (SI units).

Sources are given per constant. Two Earth radii are used on purpose:

* ``R_IGRF_REF_M`` = 6371.2 km is the *reference radius* a of the IGRF
  spherical-harmonic expansion (thesis eq A.1, IAGA IGRF-14 release). It is a
  model constant of the field coefficients and must not be changed.
* ``R_EARTH_M`` = 6371.0088 km is the IUGG mean Earth radius R1. The thesis
  treats the Earth as a sphere (§2.1.4); this radius is used for the altitude
  output ``alt_m`` (height above that sphere) and for the cylindrical Earth
  shadow of the solar-pressure model.
"""
from __future__ import annotations

#: Earth gravitational parameter (m^3/s^2), thesis §2.3.5 / scenario.md (EGM-96/WGS-84 value).
MU_E_M3PS2 = 3.986004418e14

#: IGRF reference radius a (m), IAGA IGRF-14 (thesis eq A.1 "R_E").
R_IGRF_REF_M = 6371.2e3

#: Mean Earth radius R1 (m), IUGG; spherical-Earth altitude and shadow.
R_EARTH_M = 6371.0088e3

#: Earth rotation rate (rad/s), WGS-84 (mean sidereal rate); used for the
#: velocity of the co-rotating atmosphere (thesis §2.3.3).
OMEGA_E_RADPS = 7.2921151467e-5

#: Solar flux constant at 1 AU (W/m^2), thesis §2.3.4 (mean value 1385 W/m^2).
SOLAR_FLUX_WPM2 = 1385.0

#: Speed of light (m/s), as printed in thesis §2.3.4.
C_LIGHT_MPS = 2.998e8

#: Astronomical unit (m), IAU 2012 resolution B2.
AU_M = 1.495978707e11

#: Julian date of J2000.0 (TT / UT1 reference epoch of the IAU-82 GMST formula).
JD_J2000 = 2451545.0

#: Seconds per day.
DAY_S = 86400.0
