"""Every vehicle class implements the protocol the runtime drives it through, with matching signatures."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

from iterplan.simulators.kinematic import KinematicVehicle
from iterplan_compiler.compile import compile_task_file
from runtime.mavlink import MavlinkVehicle
from runtime.plan import Plan
from runtime.vehicle import FlightVehicle, Pose, ResumableVehicle, Vehicle

TASKS = Path(__file__).resolve().parent.parent / "tasks"


def _protocols(proto) -> list[type]:
    return [c for c in proto.__mro__ if getattr(c, "_is_protocol", False) and c.__module__ == "runtime.vehicle"]


def protocol_problems(cls: type, proto: type, instance=None) -> list[str]:
    """What ``cls`` lacks or does differently from ``proto``: methods (same parameters, kinds and defaults),
    properties, and attributes (on ``instance``)."""
    problems = []
    for p in _protocols(proto):
        for name, member in vars(p).items():
            if name.startswith("_"):
                continue
            impl = inspect.getattr_static(cls, name, None)
            if isinstance(member, property):
                if not isinstance(impl, property):
                    problems.append(f"{name}: not a property")
            elif inspect.isfunction(member):
                if not inspect.isfunction(impl):
                    problems.append(f"{name}: missing")
                    continue
                want = list(inspect.signature(member).parameters.values())
                got = list(inspect.signature(impl).parameters.values())
                shape = [(q.name, q.kind, q.default) for q in want]
                if [(q.name, q.kind, q.default) for q in got] != shape:
                    problems.append(f"{name}: signature {inspect.signature(impl)}, expected {inspect.signature(member)}")
        for name in vars(p).get("__annotations__", {}):
            if instance is not None and not hasattr(instance, name):
                problems.append(f"{name}: attribute missing")
    return problems


def kinematic() -> KinematicVehicle:
    return KinematicVehicle(Pose(0.0, 0.0, 0.0), 17.0, 50.0, 100.0)


def mavlink_vehicle(tmp_path: Path) -> MavlinkVehicle:
    _, plan_path = compile_task_file(TASKS / "fire_patrol.yaml").write(tmp_path)
    # the constructor does no I/O: nothing listens on this port, and nothing needs to
    return MavlinkVehicle("udpout:127.0.0.1:9", Plan.load(plan_path))


def test_kinematic_vehicle_implements_resumable_vehicle():
    v = kinematic()
    assert protocol_problems(KinematicVehicle, ResumableVehicle, v) == []
    assert isinstance(v, ResumableVehicle) and isinstance(v, Vehicle)


def test_mavlink_vehicle_implements_flight_vehicle(tmp_path):
    v = mavlink_vehicle(tmp_path)
    assert protocol_problems(MavlinkVehicle, FlightVehicle, v) == []
    assert isinstance(v, FlightVehicle) and isinstance(v, ResumableVehicle) and isinstance(v, Vehicle)


def test_the_check_finds_a_missing_method_and_a_changed_signature():
    class NoCircle(KinematicVehicle):
        circle = None

    class OtherWait(KinematicVehicle):
        def wait(self, seconds: float, hurry: bool) -> None:
            """Not the protocol's signature."""

    assert protocol_problems(NoCircle, Vehicle) == ["circle: missing"]
    assert [p.split(":")[0] for p in protocol_problems(OtherWait, Vehicle)] == ["wait"]


@pytest.mark.parametrize("name", ["connect", "upload_fence", "wait_landed", "return_home"])
def test_the_kinematic_vehicle_is_not_a_flight_vehicle(name):
    assert f"{name}: missing" in protocol_problems(KinematicVehicle, FlightVehicle)
