"""The Python side of the inner loops (aircraft/systems/uav_autopilot.xml): commands in, state out.

The loops themselves run inside JSBSim at the simulation rate; this module only writes their
inputs (converted from SI at :mod:`flight_sim.jsbsim_boundary`'s constants) and reads the state
guidance needs (:data:`flight_sim.jsbsim_boundary.STATE_CHANNELS`, converted there), through
cached property nodes (about 0.1 microsecond per access).
"""

from __future__ import annotations

from .guidance import AircraftState, GuidanceCommand
from .jsbsim_boundary import M_TO_FT, N_TO_LBF, JSBSimModel, StateSample

__all__ = ["InnerLoops", "COMMAND_PROPERTIES"]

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
        self.read_state = model.state_reader()
        """Read the state now (:class:`flight_sim.jsbsim_boundary.StateSample`, SI)."""
        self._cmd_nodes = [model.node(p) for p in COMMAND_PROPERTIES]
        # Bound methods, looked up once: command() runs at every guidance step.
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

    def state(self, sample: StateSample, east_m: float, north_m: float) -> AircraftState:
        """The guidance state (SI) from a :meth:`read_state` sample and the local position."""
        return AircraftState(
            sample.t_s, east_m, north_m, sample.alt_m - self.home_alt_m,
            sample.ve_mps, sample.vn_mps, sample.vd_mps, sample.airspeed_mps,
            sample.roll_rad, sample.rho_kg_m3,
        )
