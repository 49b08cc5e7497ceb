"""A mission's energy budget: predicted electrical energy per leg and in total, and its battery share.

Each leg joins two consecutive navigation items of the mission (mission_items.mission_waypoints_enu;
for a mission that loops with a DO_JUMP, one lap including the leg back to the first item). It is
flown at the airspeed commanded when it starts (the last DO_CHANGE_SPEED before its end item, else
the mission's cruise airspeed), straight over its length ``L``, then turns at its end item onto the
next leg by the heading change ``dpsi`` at the bank limit ``phi``:

    t_turn = dpsi v / (g tan phi),    n^2 = 1 + a_n^2 / g^2 = 1 / cos^2 phi
    E_steady = P_el(v, 1) L / v + (P_el(v, n^2) - P_el(v, 1)) t_turn                [J]

and changes its speed from the previous item's commanded airspeed ``v_a`` to its own ``v``:
the kinetic change ``dK = m (v^2 - v_a^2) / 2`` is paid by thrust, and a slowing leg's kinetic
energy replaces thrust work, but never below none (no free braking: the thrust work of a leg is
``E_T' = max(0, E_T + dK)`` with ``E_T`` the same leg's steady thrust work from the thrust fit):

    E_leg = E_steady + (E_T' - E_T) P_el(v) / P_T(v)                                 [J]

with ``P_el`` the airframe's identified electrical power model (flight_sim.identify
.ElectricalPowerModel, eq. (2): ``p0 + e1 v^3 + e2 n^2 / v``), which the caller passes in (it
comes from an identification; this package does not run one). The turn's path is counted inside
``L`` (a fly-by turn); climbs, winds, the approach to the first item and the speed changes
inside a leg (the thinned mission commands one airspeed per leg) are left out. The battery
share is ``E / capacity`` with the capacity as the live vehicle takes it: BATT_CAPACITY [mAh] x
the battery model's nominal voltage (telemetry.BatteryModel).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.errors import InputError
from planner.files import atomic_write_text

from .mission_items import MavCmd, Mission, mission_waypoints_enu
from .run_directory import FILE_NAMES
from .telemetry import BatteryModel

__all__ = ["LegEnergy", "MissionEnergy", "mission_energy", "write_mission_energy", "capacity_Wh_from_params",
           "MISSION_ENERGY_FILE"]

MISSION_ENERGY_FILE = FILE_NAMES["mission_energy"]  # the run directory's name for it, used beside any mission
G_MPS2 = 9.80665


class MissionEnergyError(InputError):
    """A mission energy budget cannot be computed (the message names the field and value)."""


@dataclass(frozen=True)
class LegEnergy:
    """One leg: from item ``from_seq`` to item ``to_seq`` (wire sequence numbers)."""

    leg: int
    from_seq: int
    to_seq: int
    length_m: float
    airspeed_mps: float
    turn_deg: float
    time_s: float
    kinetic_change_J: float
    energy_Wh: float
    battery_pct: float


@dataclass(frozen=True)
class MissionEnergy:
    """The budget: legs, totals [Wh, %, s], the capacity [Wh] and whether it is one lap of a loop."""

    legs: tuple[LegEnergy, ...]
    energy_Wh: float
    battery_pct: float
    time_s: float
    capacity_Wh: float
    per_lap: bool

    def csv_text(self) -> str:
        """``mission_energy.csv``: one row per leg, then a ``total`` row."""
        out = io.StringIO()
        w = csv.writer(out, lineterminator="\n")
        w.writerow(["leg", "from_seq", "to_seq", "length_m", "airspeed_mps", "turn_deg", "time_s", "kinetic_change_J",
                    "energy_Wh", "battery_pct"])
        for g in self.legs:
            w.writerow([g.leg, g.from_seq, g.to_seq, f"{g.length_m:.1f}", f"{g.airspeed_mps:.2f}", f"{g.turn_deg:.1f}",
                        f"{g.time_s:.1f}", f"{g.kinetic_change_J:.1f}", f"{g.energy_Wh:.4f}", f"{g.battery_pct:.4f}"])
        w.writerow(["total", "", "", f"{sum(g.length_m for g in self.legs):.1f}", "", "", f"{self.time_s:.1f}", "",
                    f"{self.energy_Wh:.4f}", f"{self.battery_pct:.4f}"])
        return out.getvalue()


def capacity_Wh_from_params(values) -> float:
    """Battery capacity [Wh] from parameter (name, value, type) triples: BATT_CAPACITY (or PX4's
    BAT1_CAPACITY) [mAh] x BatteryModel's nominal voltage [V] / 1000, as the live vehicle does."""
    for name, value, _kind in values:
        if name in ("BATT_CAPACITY", "BAT1_CAPACITY"):
            return float(value) * BatteryModel().voltage_V / 1000.0
    raise MissionEnergyError("parameters: no BATT_CAPACITY / BAT1_CAPACITY to take the battery capacity from")


def _leg_airspeeds(mission: Mission, seqs: list[int]) -> list[float]:
    """The airspeed in effect while flying to each navigation item in ``seqs`` [m/s]."""
    speed = mission.cruise_airspeed_mps
    out, k = [], 0
    for seq, it in enumerate(mission.items):
        if it.command == MavCmd.DO_CHANGE_SPEED and it.param2 > 0 and int(it.param1) in (0, 1):
            speed = float(it.param2)
        if k < len(seqs) and seq == seqs[k]:
            out.append(speed)
            k += 1
    return out


def mission_energy(mission: Mission, model, *, capacity_Wh: float, bank_limit_deg: float = 30.0,
                   g_mps2: float = G_MPS2) -> MissionEnergy:
    """The mission's energy budget (module docstring). ``model``: anything with
    ``power_W(airspeed_mps, load_factor_sq)`` [W], ``thrust_power_W`` [W], ``electrical_per_thrust``
    and ``mass_kg`` (flight_sim.identify.ElectricalPowerModel; mass 0 leaves speed changes out)."""
    if not (capacity_Wh > 0 and math.isfinite(capacity_Wh)):
        raise MissionEnergyError(f"capacity_Wh = {capacity_Wh}: must be finite and > 0")
    if not 0.0 < bank_limit_deg < 90.0:
        raise MissionEnergyError(f"bank_limit_deg = {bank_limit_deg}: must lie in (0, 90)")
    seqs, east, north, _up = mission_waypoints_enu(mission)
    loops = bool(mission.items) and mission.items[-1].command == MavCmd.DO_JUMP
    if len(seqs) < 2:
        raise MissionEnergyError(f"mission: {len(seqs)} navigation items with a position, a budget needs at least 2")
    speeds = _leg_airspeeds(mission, list(seqs))
    pts = np.column_stack([east, north]).astype(float)
    pairs = [(k - 1, k) for k in range(1, len(seqs))] + ([(len(seqs) - 1, 0)] if loops else [])
    tan_phi = math.tan(math.radians(bank_limit_deg))
    n2_turn = 1.0 + tan_phi**2
    legs = []
    for index, (a, b) in enumerate(pairs):
        d = pts[b] - pts[a]
        length = float(math.hypot(*d))
        v = speeds[b]
        follow = pairs[index + 1] if index + 1 < len(pairs) else (pairs[0] if loops else None)
        nxt = pts[follow[1]] - pts[b] if follow is not None else None
        turn = 0.0
        if nxt is not None and length > 0 and math.hypot(*nxt) > 0:
            turn = abs(math.atan2(d[0] * nxt[1] - d[1] * nxt[0], d[0] * nxt[0] + d[1] * nxt[1]))
        t_straight = length / v
        t_turn = turn * v / (g_mps2 * tan_phi)
        p_level = float(model.power_W(v, 1.0))
        energy_J = p_level * t_straight + (float(model.power_W(v, n2_turn)) - p_level) * t_turn
        d_kinetic = 0.5 * float(model.mass_kg) * (v**2 - speeds[a] ** 2)
        pt_level = float(model.thrust_power_W(v, 1.0))
        thrust_J = pt_level * t_straight + (float(model.thrust_power_W(v, n2_turn)) - pt_level) * t_turn
        energy_J += (max(0.0, thrust_J + d_kinetic) - thrust_J) * model.electrical_per_thrust(v)
        wh = energy_J / 3600.0
        legs.append(LegEnergy(index + 1, int(seqs[a]), int(seqs[b]), length, float(v), math.degrees(turn), t_straight,
                              d_kinetic, wh, 100.0 * wh / capacity_Wh))
    total = sum(g.energy_Wh for g in legs)
    return MissionEnergy(tuple(legs), total, 100.0 * total / capacity_Wh, sum(g.time_s for g in legs), float(capacity_Wh), loops)


def write_mission_energy(budget: MissionEnergy, path: str | Path) -> Path:
    """Write :meth:`MissionEnergy.csv_text` atomically; the path."""
    atomic_write_text(path, budget.csv_text())
    return Path(path)
