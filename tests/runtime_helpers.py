"""Helpers for runtime tests: compile and synthesise a task, build a simulated mission."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from iterplan.loader import prepare
from iterplan.simulators.kinematic import KinematicVehicle
from iterplan_compiler.compile import compile_task_file
from runtime.controller import Controller
from runtime.plan import Plan
from runtime.vehicle import Pose
from runtime.workspace import Locations, home_pose


def prepared(task: Path, workdir: Path) -> tuple[Plan, Controller]:
    """Plan and controller for a task file (compiled and synthesised into workdir)."""
    plan_path, ctrl_path, _ = prepare(task, workdir)
    return Plan.load(plan_path), Controller.load(ctrl_path)


def sim_vehicle(plan: Plan) -> KinematicVehicle:
    """A simulated UAV at the plan's home."""
    v = plan.vehicle
    return KinematicVehicle(Pose(*home_pose(plan)), float(v.speed), float(v.min_turn_radius), float(v.altitude))


def write_task(path: Path, text: str) -> Path:
    """Write a task file and return its path."""
    path.write_text(text)
    return path


@cache
def spec_of(task: str) -> str:
    """The compiled spec text of a task file (cached)."""
    return compile_task_file(task).spec_text


def locations(plan: Plan) -> Locations:
    """The plan's locations."""
    return Locations.from_plan(plan)
