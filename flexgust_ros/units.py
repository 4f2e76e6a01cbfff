"""SI and US customary units: the conversion factors, and the units of the outputs in reports.

The package computes in SI.  The paper (Patil & Taylor, AIAA 2006-1638) and its aircraft file use
US customary units, so reports, JSON documents and figures give results in both: every JSON key
carries its unit (``rms_n_m`` and ``rms_lb_ft``).  This module is the one place for the factors
(exact by definition: 1 ft = 0.3048 m, 1 lbm = 0.45359237 kg, 1 lbf = 1 lbm x 9.80665 m/s^2) and
for the table that maps each SI output unit to its US unit and to the JSON key suffixes of both.
"""

from __future__ import annotations

import math

from .errors import InputError

#: [m] one foot
FT_M = 0.3048
#: [N] one pound-force
LBF_N = 4.4482216152605
#: [kg] one pound-mass
LBM_KG = 0.45359237
#: [kg] one slug = 1 lbf s^2 / ft
SLUG_KG = LBF_N / FT_M

#: SI output unit -> (JSON key suffix, US customary unit, its JSON key suffix, factor: value_us = factor * value_si)
UNIT_KEYS = {
    "N m": ("n_m", "lb-ft", "lb_ft", 1.0 / (LBF_N * FT_M)),
    "N": ("n", "lb", "lb", 1.0 / LBF_N),
    "m/s": ("m_per_s", "ft/s", "ft_per_s", 1.0 / FT_M),
    "rad/s": ("rad_per_s", "rad/s", "rad_per_s", 1.0),
    "m": ("m", "ft", "ft", 1.0 / FT_M),
    "rad": ("rad", "deg", "deg", 180.0 / math.pi),
}

#: JSON key suffix -> unit, for both unit systems ('n_m' -> 'N m', 'lb_ft' -> 'lb-ft')
KEY_UNITS = {key: unit for si, (si_key, us, us_key, _) in UNIT_KEYS.items() for key, unit in ((si_key, si),
                                                                                             (us_key, us))}


def us_unit(si_unit):
    """(unit, factor) of the paper's US customary unit for an SI output unit: value_us = factor * value_si."""
    try:
        _, unit, _, factor = UNIT_KEYS[si_unit]
    except KeyError:
        raise InputError(f"no US customary unit for {si_unit!r}; expected one of {', '.join(UNIT_KEYS)}") from None
    return unit, factor


def unit_key(unit):
    """Key suffix of a unit (SI or US) for JSON names: 'N m' -> 'n_m', 'lb-ft' -> 'lb_ft', 'm/s' -> 'm_per_s'."""
    for key, name in KEY_UNITS.items():
        if name == unit:
            return key
    raise InputError(f"no JSON key for the unit {unit!r}; expected one of {', '.join(KEY_UNITS.values())}")
