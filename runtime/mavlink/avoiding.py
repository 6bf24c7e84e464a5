"""A MAVLink vehicle round no-fly regions: its clearance, the way back to the landing, re-planned approaches.

The hybrid layer plans every path round the plan's no-fly regions (``runtime.avoid``) and hands the
planner to the vehicle (``avoid``), so the paths the vehicle makes itself go round them too: a
re-planned approach after a miss, and the way home. ArduPlane's own way to its landing is a straight
line (DO_LAND_START, RTL), so with no-fly regions the layer has the aircraft fly the planned path to
the start of the landing approach in GUIDED first (``land(path)``), then lands as usual.
"""

from __future__ import annotations

from ..motion import ArrivalDetector
from ..vehicle import Pose
from .errors import FlightError
from .phases import Phase

# How far off a planned path ArduPlane flies (metres, as a fraction of the turn radius plus a
# constant): measured on the built-in simulator, within 2 m on straights and arcs, up to about 25 m
# (rho = 50 m) where a path reverses its turn, ArduPlane rolling from one bank to the other while the
# guided target moves on. The planner keeps this clearance from no-fly regions for this vehicle.
TRACKING_ERROR_RHO = 0.6
TRACKING_ERROR_METRES = 10.0


class AvoidingReturn:
    """Mixin of ``MavlinkVehicle``: the no-fly parts (see the module docstring)."""

    def _init_avoiding(self, rho: float) -> None:
        self.avoid = None   # the layer's AvoidingPlanner, when the plan has no-fly regions
        self.tracking_error = TRACKING_ERROR_RHO * float(rho) + TRACKING_ERROR_METRES
        self._land_on_arrival = False

    def return_point(self) -> tuple[float, float]:
        """Where a path home round no-fly regions must end: the start of the uploaded landing approach
        (the autopilot flies on from there), or home when the landing is RTL."""
        if self.spec.landing == "manual":
            return self.home_xy
        return self.landing_points()[0]

    def _return_along(self, path) -> None:
        """Fly ``path`` (to ``return_point()``) in GUIDED; arriving starts the landing (``_guide``)."""
        self.target_xy = (float(path.waypoints[-1][0]), float(path.waypoints[-1][1]))
        self.radius = max(self.spec.rho, 25.0)
        self.detector = ArrivalDetector(self.target_xy, self.radius)
        self.phase = Phase.GO
        self._land_on_arrival = True
        self._fly(path)

    def _path_home(self):
        """The path round the no-fly regions to ``return_point()`` (None without regions, or none found:
        then the autopilot's own way)."""
        if self.avoid is None:
            return None
        return self.avoid.plan_from_here(self._pose, self.return_point(), None)

    def _wait_return(self, timeout: float) -> None:
        """While flying the way back round the no-fly regions (``_return_along``), wait for the landing."""
        vt0 = self.link.tboot
        while self._land_on_arrival and self.phase is Phase.GO and self.link.tboot - vt0 < timeout:
            self._pump(0.02)
            if self._fault is not None:
                return

    def _fly(self, path) -> None:
        # Past the target, the hold the planner proved clear, not the straight on: the next path
        # may come seconds later (a miss, the layer choosing), and the straight may run at a region.
        super()._fly(_IntoHold(path) if getattr(path, "hold", None) is not None else path)

    def _guide(self, prev: Pose, pose: Pose) -> None:
        # On the way back round the no-fly regions, arriving is the start of the landing, not a plan event.
        if self._land_on_arrival and self.detector is not None and self.detector.update(prev, pose):
            self.land()
            return
        super()._guide(prev, pose)

    def _replan(self) -> None:
        """A fresh path to the current target from where the aircraft is, round the no-fly regions if any.

        A miss can leave the aircraft heading at a region, with no path from where it is: it then
        holds on a circle clear of the regions and leaves it towards the target (``plan_from_here``);
        only when no pose of that circle has a path either is it a fault."""
        if self.avoid is None or self.target_xy is None:
            super()._replan()
            return
        if self._fault is not None:
            # no way found already: the plan raises that fault next. Planning again at every position
            # meanwhile (tens of ms each) kept SITL's runtime behind its link for 11 s of vehicle time.
            return
        path = self.avoid.plan_from_here(self._pose, self.target_xy, None)
        if path is None:
            self._set_fault(FlightError("no path round the no-fly regions from here to the target"))
            return
        self._fly(path)


class _IntoHold:
    """``path`` whose ``extended`` is its ``extended_into_hold`` (``runtime.avoid.HeldPath``), for the carrot."""

    def __init__(self, path):
        self.path = path

    def __getattr__(self, name):
        return getattr(self.path, name)

    def extended(self, distance: float):
        return self.path.extended_into_hold(distance)
