"""The Python side of the inner loops (aircraft/systems/uav_autopilot.xml): commands in, state out.

The loops themselves run inside JSBSim at the simulation rate; this module only writes their
inputs (converted from SI at :mod:`flight_sim.jsbsim_boundary`'s constants) and reads the state
guidance needs, through cached property nodes (about 0.1 microsecond per access).
"""

from __future__ import annotations

from .guidance import AircraftState, GuidanceCommand
from .jsbsim_boundary import FT_TO_M, M_TO_FT, N_TO_LBF, SLUG_PER_FT3_TO_KG_PER_M3, JSBSimModel

__all__ = ["InnerLoops", "STATE_PROPERTIES", "COMMAND_PROPERTIES"]

# Order matters: InnerLoops.read_raw returns the values in this order.
STATE_PROPERTIES = (
    "simulation/sim-time-sec",
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/h-sl-ft",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "velocities/vt-fps",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "aero/alpha-rad",
    "atmosphere/rho-slugs_ft3",
    "propulsion/engine[0]/thrust-lbs",
    "energy/thrust-power-ftlbps",
    "energy/drag-power-ftlbps",
    "energy/shaft-power-ftlbps",
    "energy/brake-power-ftlbps",
    "fcs/throttle-pos-norm[0]",
    "fcs/speedbrake-pos-norm",
    "propulsion/engine[0]/propeller-rpm",
    "position/h-agl-ft",
    "velocities/r-rad_sec",
    "atmosphere/total-wind-north-fps",  # steady wind + gusts + turbulence, what the aerodynamics saw
    "atmosphere/total-wind-east-fps",
)
COMMAND_PROPERTIES = (
    "ap/vt-cmd-fps",
    "ap/thrust-ff-lbs",
    "ap/roll-cmd-rad",
    "ap/alpha-ff-rad",
    "ap/h-cmd-ft",
    "ap/hdot-ff-fps",
)


class InnerLoops:
    """Engage the XML autopilot, send it guidance commands, read the state back.

    ``home_alt_m`` is the geodetic height of the scenario origin; guidance altitudes are above it.
    The caller supplies the east/north position (flight_sim.fly linearises pymap3d's geodesy
    about home for guidance; the flight log recomputes positions exactly with pymap3d).
    """

    def __init__(self, model: JSBSimModel, home_alt_m: float) -> None:
        self.model = model
        self.home_alt_m = home_alt_m
        self._state_nodes = [model.node(p) for p in STATE_PROPERTIES]
        self._cmd_nodes = [model.node(p) for p in COMMAND_PROPERTIES]
        # Bound methods, looked up once: the two calls below run at every guidance step.
        self._getters = [node.get_double_value for node in self._state_nodes]
        self._setters = [node.set_double_value for node in self._cmd_nodes]
        self._engaged = model.node("ap/engaged")

    def engage(self, cmd: GuidanceCommand) -> None:
        """Write a first command, then hand the actuators to the autopilot (bumpless from trim)."""
        self.command(cmd)
        self._engaged.set_double_value(1.0)

    def set_airspeed_floor(self, airspeed_mps: float) -> None:
        """The lowest airspeed guidance allows; deceleration (idle propeller, speed brake) fades out above it (0: no floor)."""
        self.model.set("ap/vt-floor-fps", airspeed_mps * M_TO_FT)

    def disable_alpha_limiter(self) -> None:
        """Switch off the pitch channel's alpha limiter (``ap/gain/alpha-limit-per-rad`` = 0): a plain autopilot."""
        self.model.set("ap/gain/alpha-limit-per-rad", 0.0)

    def disengage(self) -> None:
        self._engaged.set_double_value(0.0)

    def command(self, cmd: GuidanceCommand) -> None:
        v_set, thrust_set, roll_set, alpha_set, h_set, hdot_set = self._setters
        v_set(cmd.airspeed_mps * M_TO_FT)
        thrust_set(cmd.thrust_ff_N * N_TO_LBF)
        roll_set(cmd.roll_rad)
        alpha_set(cmd.alpha_ff_rad)
        h_set((self.home_alt_m + cmd.up_m) * M_TO_FT)
        hdot_set(cmd.climb_ff_mps * M_TO_FT)

    def read_raw(self) -> list[float]:
        """The values of :data:`STATE_PROPERTIES`, in JSBSim's units, in that order."""
        return [get() for get in self._getters]

    def state(self, raw: list[float], east_m: float, north_m: float) -> AircraftState:
        """The guidance state (SI) from :meth:`read_raw`'s values and the local position."""
        return AircraftState(
            raw[0], east_m, north_m, raw[3] * FT_TO_M - self.home_alt_m,
            raw[5] * FT_TO_M, raw[4] * FT_TO_M, raw[6] * FT_TO_M, raw[7] * FT_TO_M,
            raw[8], raw[12] * SLUG_PER_FT3_TO_KG_PER_M3,
        )
