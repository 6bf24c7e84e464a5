"""Waiting for an automatic landing to touch down, keeping every fault met on the way.

``LandingWait`` is a part of ``MavlinkVehicle`` (``runtime.mavlink.vehicle``).
"""

from __future__ import annotations

import time

from .modes import AUTO
from .phases import Phase


class LandingWait:
    """``wait_landed`` and the faults during the landing."""

    def wait_landed(self, timeout: float = 1800.0) -> str:
        """Wait (``timeout`` vehicle seconds) for an automatic landing to touch down.

        Returns "landed", "on the ground", "returning (RTL)", "landing timed out" or "link closed".
        A fault during the landing (battery low, link lost, a fence breach) cannot abort it, since
        the landing is the safe state, but it is never dropped: the answer ends with
        "(during the landing: ...)" and ``landing_faults`` lists them.
        """
        if self.link.conn is None:
            return "link closed"
        self._wait_return(timeout)
        if self.phase is Phase.LANDED:
            return "landed"
        if self.phase is Phase.GROUND and not self.armed:
            return "on the ground"
        if self.phase is not Phase.LANDING:
            return "returning (RTL)" if self.phase is Phase.RTL else f"still flying ({self.phase})"
        self.landing_faults = [str(self._fault)] if self._fault is not None else []
        self._fault = None
        vt0 = self.link.tboot
        not_auto_since = None
        while self.phase is not Phase.LANDED:
            self._pump(0.02)
            self._note_landing_fault()
            if self.mode != AUTO:
                not_auto_since = self.link.tboot if not_auto_since is None else not_auto_since
                if self.link.tboot - not_auto_since > 30.0:
                    return self._with_faults(f"the pilot has it ({self.mode_name})")
            else:
                not_auto_since = None
            if self.link.tboot - vt0 > timeout or (self._link_lost and time.monotonic() - self._lost_since >
                                                   self.config.link_give_up):
                return self._with_faults("landing timed out")
        return self._with_faults("landed")

    def _note_landing_fault(self) -> None:
        # nothing left to abort (the landing is the safe state), but the operator must hear of it
        if self._fault is not None:
            text = str(self._fault)
            if text not in self.landing_faults:
                self.landing_faults.append(text)
                self.status(f"during the landing: {text}")
            self._fault = None

    def _with_faults(self, how: str) -> str:
        return f"{how} (during the landing: {'; '.join(self.landing_faults)})" if self.landing_faults else how
