"""Valves and tubing of the soft arm's six chambers: a finite supply, choked orifice flow, a flow
limit, and venting to atmosphere.

Each chamber sits behind a proportional valve fed from a supply at `supply_kpa` (gauge). The
valve opens towards the supply when the (delayed) setpoint is above the chamber pressure and
towards atmosphere when below; within `band_kpa` of the setpoint the opening is proportional,
outside it the valve is fully open. The flow through the open valve is the ISO 6358 orifice
model (sonic conductance C, critical pressure ratio b):

    q = C P_up                                  if P_down / P_up <= b   (choked)
    q = C P_up sqrt(1 - ((r - b) / (1 - b))^2)  otherwise, r = P_down / P_up

(q in standard litres per second, P absolute in bar), capped at the valve's rated flow
`flow_limit_l_s`. The flow changes the chamber pressure as a polytropic process in the
chamber and line volume V (n = 1: isothermal, the slow limit; n = 1.4: adiabatic):

    dp/dt = n P_atm q / V

Filling draws from the supply: with the committed C and supply, the orifice would pass more
than the rated flow at every chamber pressure, so filling is flow-limited, a constant rate
n P_atm q_max / V from 0 to 90 kPa, and neither the orifice nor the supply acts on it (they do
with a lower supply or C). Venting discharges the chamber itself to atmosphere through the
orifice (the upstream pressure falls as it empties and the flow chokes only near the top), so C
shapes venting: it is the slower direction and slows down towards 0 kPa. docs/soft_arm.md's
measurements give both rates.
The transport delay of the lines (the pressure wave's travel and the valve's switching) is a
dead time in front of all this (plant.py holds its buffer).

Sources: the orifice model is ISO 6358-1 (b = 0.3 is a typical small valve's value); V, C, the
supply and the flow limit are assumptions of a few-metre 4 mm line and a small proportional
valve, with C fitted by `systems/soft_arm/calibrate.py` (docs/soft_arm.md lists the values); at the
fitted C filling is flow-limited, so C acts on the venting only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

P_ATM_KPA = 101.325


@dataclass(frozen=True)
class Valves:
    """The six chambers' valves and lines (all alike). Pressures in kPa gauge, times in s."""

    supply_kpa: float = 250.0
    conductance_l_s_bar: float = 0.0637  # fitted (calibrate.py); ISO 6358 sonic conductance C, standard litres / (s bar)
    critical_ratio: float = 0.3  # ISO 6358 b
    volume_l: float = 0.06  # chamber plus line
    flow_limit_l_s: float = 0.15  # the valve's rated flow (standard l/s)
    band_kpa: float = 5.0  # proportional band of the valve's opening
    polytropic: float = 1.0

    def full_rate(self, pressure: np.ndarray, filling: np.ndarray) -> np.ndarray:
        """dp/dt (kPa/s) with the valve fully open towards the supply (filling) or atmosphere."""
        absolute = pressure + P_ATM_KPA
        up = np.where(filling, self.supply_kpa + P_ATM_KPA, absolute)
        down = np.where(filling, absolute, P_ATM_KPA)
        r = np.minimum(down / up, 1.0)
        b = self.critical_ratio
        phi = np.sqrt(np.maximum(1.0 - np.square(np.maximum(r - b, 0.0) / (1.0 - b)), 0.0))
        flow = np.minimum(self.conductance_l_s_bar * up / 100.0 * phi, self.flow_limit_l_s)
        return self.polytropic * P_ATM_KPA * flow / self.volume_l

    def step(self, pressure: np.ndarray, setpoint: np.ndarray, dt: float) -> np.ndarray:
        """The chamber pressures one sample later. Within the band the valve is a first-order
        approach at the full rate's own speed (exact over the sample, so a 10 ms sample stays
        stable where the band's time constant is a few ms); outside it the change is the full
        rate's (the flow limit or the orifice's choked flow)."""
        error = setpoint - pressure
        rate = self.full_rate(pressure, error > 0)
        change = np.minimum(np.abs(error) * -np.expm1(-rate * dt / self.band_kpa), rate * dt)
        return pressure + np.sign(error) * change
