"""The vehicle of the fast simulator: the fixed-wing model on a mission clock.

It plays the part an autopilot plays in flight: it takes off, flies the motion
planner's path, reports ``airborne``, ``arrived`` and ``landed`` when they
happen, and keeps flying while the plan thinks. ``spend(seconds)`` is how the
interpreter charges its own computing time: the UAV flies on meanwhile, as it
does under a slow onboard computer. Time is simulated, so a three-hour mission
runs in seconds.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from enum import StrEnum

from iterplan.simulators.fixedwing import FixedWingModel
from runtime.errors import MissionError
from runtime.motion import FIXED_ARRIVAL_TOLERANCE, ArrivalDetector, plan_path
from runtime.records import track_records
from runtime.vehicle import Pose


class KinematicError(MissionError):
    """The simulation cannot go on (for example nothing will ever happen): exit 1."""


class KinematicPhase(StrEnum):
    """Where the simulated flight is."""

    GROUND = "ground"
    TAKEOFF = "takeoff"
    FLYING = "flying"
    LANDING = "landing"          # flying home
    DESCENDING = "descending"    # circling home down to the ground
    LANDED = "landed"


_STILL = (KinematicPhase.GROUND, KinematicPhase.LANDED)


class KinematicVehicle:
    """A simulated fixed-wing UAV driven through the runtime's vehicle interface."""

    def __init__(self, home: Pose, speed: float, min_turn_radius: float, altitude: float, *,
                 dt: float = 0.1, climb_rate: float = 5.0, track_every: float = 1.0, max_wait: float = 6 * 3600):
        self.home = home
        self.rho = float(min_turn_radius)
        self.cruise_altitude = float(altitude)
        self.model = FixedWingModel(copy.copy(home), speed, min_turn_radius, 0.0, climb_rate)
        self.dt = float(dt)
        self.events: deque[str] = deque()
        self.phase = KinematicPhase.GROUND
        self.detector = None
        self.t = 0.0
        self._carry = 0.0
        self.track = track_records()   # (t, x, y, alt, heading) a second, in columns: reads like a list
        self.track_every = float(track_every)
        self._next_sample = 0.0
        self.max_wait = float(max_wait)
        self.distance = 0.0
        self.messages: list[tuple[float, str]] = []

    # ---- the vehicle interface the layer and the interpreter use ------------------

    def now(self) -> float:
        """Mission time, seconds."""
        return self.t

    def pose(self) -> Pose:
        """Where the UAV is (on the ground: home)."""
        return self.model.pose

    @property
    def altitude(self) -> float:
        """Height above home, metres."""
        return self.model.altitude

    def takeoff(self) -> None:
        """Automatic take-off along the home heading to the cruise altitude."""
        self.phase = KinematicPhase.TAKEOFF
        self.model.t = self.t
        self.model.fly_heading(self.home.heading)
        self.model.set_altitude(self.cruise_altitude)

    def go(self, path, target, radius: float) -> None:
        """Fly the planned path; ``arrived`` when passing within ``radius`` of the target."""
        # Past the target, hold the arrival heading (not the last short chord's).
        self.model.follow(path.extended(3 * self.rho))
        if getattr(path, "fixed_arrival", False):  # the task asked for this heading: arrive on it
            self.detector = ArrivalDetector(target, radius, path.end_pose.heading, FIXED_ARRIVAL_TOLERANCE)
        else:
            self.detector = ArrivalDetector(target, radius)

    def land(self, path=None) -> None:
        """Fly home (along ``path`` if given: one round no-fly regions), then descend; ``landed`` on touchdown."""
        if path is None:
            path = plan_path(self.model.pose, (self.home.x, self.home.y), self.rho, None)
        self.model.follow(path.waypoints)
        self.detector = ArrivalDetector((self.home.x, self.home.y), max(self.rho, 25.0))
        self.phase = KinematicPhase.LANDING

    def loiter(self) -> None:
        """Circle where the UAV is."""
        p = self.model.pose
        self.model.loiter((p.x, p.y), self.rho * 1.5)

    def circle(self, centre) -> None:
        """Circle a point (staying at a location while a sensor is asked again)."""
        self.model.loiter(centre, self.rho * 1.5)

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` of mission time pass, flying on."""
        self._advance(seconds)

    def photo(self) -> None:
        """The simulated camera needs nothing from the airframe."""

    def safe_state(self, why: str) -> None:
        """Stop acting on the plan: loiter where the UAV is."""
        self.messages.append((self.t, f"safe state (loiter): {why}"))
        if self.phase not in _STILL:
            self.loiter()

    def spend(self, seconds: float) -> None:
        """The runtime computed for ``seconds``: the UAV flies on meanwhile."""
        self._carry += seconds
        if self._carry >= self.dt:
            whole = self._carry - (self._carry % self.dt)
            self._carry -= whole
            self._advance(whole)

    def wait_event(self, deadline: float | None = None) -> None:
        """Let time pass until the vehicle has an event for the plan (or ``deadline``)."""
        waited = 0.0
        while not self.events:
            if deadline is not None and self.t >= deadline:
                return
            if waited > self.max_wait:
                raise KinematicError(f"no vehicle event in {self.max_wait:.0f} s of mission time "
                               f"(phase {self.phase}): the plan waits for something that cannot happen")
            self._advance(self.dt * 10, stop_on_event=True)
            waited += self.dt * 10

    def finish(self) -> None:
        """Record the last pose, so the drawn track ends where the UAV is."""
        m = self.model
        self.track.append((self.t, m.pose.x, m.pose.y, m.altitude, m.pose.heading))

    # ---- the journal's part (ResumableVehicle) ---------------------------------------
    # A simulated aircraft lives in the runtime's process and dies with it, so what a
    # resumed run can carry on is the clock and the distance flown, not a flight.

    def start_clock(self, offset: float = 0.0) -> None:
        """Mission time 0 (plus ``offset``) is now."""
        self.t = float(offset)
        self._next_sample = self.t

    def snapshot(self) -> dict:
        """The clock, the distance flown and the phase (JSON-able)."""
        return {"t": self.t, "distance": self.distance, "phase": self.phase.value}

    def restore(self, snap: dict) -> None:
        """Carry the clock and the distance on from ``snapshot()``'s dict."""
        self.t = float(snap.get("t", self.t))
        self.distance = float(snap.get("distance", self.distance))

    def photo_taken(self, record: dict) -> None:
        """The layer's photo record: the simulated camera needs nothing more."""

    # ---- simulation ------------------------------------------------------------------

    def _advance(self, duration: float, stop_on_event: bool = False) -> None:
        if self.phase in _STILL:
            self.t += duration
            return
        steps = max(1, int(round(duration / self.dt)))
        m = self.model
        pose, dt, step, track, hypot = m.pose, self.dt, m.step, self.track, math.hypot
        # Steps that cannot arrive need no arrival check (most of a leg, and the check
        # is a third of a step's cost): each step moves at most speed * dt (a chord of
        # an arc of that length), so while the UAV is farther than the acceptance
        # radius plus that from the target, no step's closest approach is within it.
        safe = self._safe_steps(m.speed * dt)
        # the clock, the distance and the next sample in locals (the same sums, in the same order)
        t, distance, next_sample, every, events = self.t, self.distance, self._next_sample, self.track_every, self.events
        try:
            for _ in range(steps):
                x0, y0, h0 = pose.x, pose.y, pose.heading
                step(dt)
                t += dt
                distance += hypot(pose.x - x0, pose.y - y0)
                if safe > 0:
                    safe -= 1
                else:
                    self._check(Pose(x0, y0, h0))
                    safe = self._safe_steps(m.speed * dt)
                if t >= next_sample:
                    track.append((t, pose.x, pose.y, m.altitude, pose.heading))
                    next_sample = t + every
                if stop_on_event and events:
                    return
        finally:
            self.t, self.distance, self._next_sample = t, distance, next_sample

    def _safe_steps(self, reach: float) -> int:
        """How many coming steps of at most ``reach`` metres need no ``_check`` (0: check the next)."""
        d, phase = self.detector, self.phase
        if phase is not KinematicPhase.FLYING and phase is not KinematicPhase.LANDING:
            return 0  # take-off and descent end on altitude, checked every step
        if d is None:  # flying with nothing to arrive at: only go() or land(), between advances, changes that
            return 1 << 62
        p = self.model.pose
        gap = math.hypot(d.target[0] - p.x, d.target[1] - p.y) - d.radius - 1e-3  # 1 mm for rounding
        return max(0, int(gap / reach) - 1) if reach > 0.0 else 0

    def _check(self, prev: Pose) -> None:
        m = self.model
        if self.phase is KinematicPhase.TAKEOFF and m.altitude >= self.cruise_altitude - 0.5:
            self.phase = KinematicPhase.FLYING
            self.events.append("airborne")
        elif self.detector is not None and self.detector.update(prev, m.pose):
            self.detector = None
            if self.phase is KinematicPhase.LANDING:
                m.loiter((self.home.x, self.home.y), self.rho * 1.5)
                m.set_altitude(0.0)
                self.phase = KinematicPhase.DESCENDING
            else:
                self.events.append("arrived")
        elif self.phase is KinematicPhase.DESCENDING and m.altitude <= 0.5:
            self.phase = KinematicPhase.LANDED
            self.events.append("landed")
