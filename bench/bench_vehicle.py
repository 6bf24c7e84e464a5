"""Simulation speed of runtime.vehicle.FixedWingModel, in steps per second.

    /work/venv/bin/python bench/bench_vehicle.py               # 2e5 steps per mode, best of 3
    /work/venv/bin/python bench/bench_vehicle.py --steps 1000000 --repeat 5

Prints a Markdown table: one row per mode (a long CSC Dubins path sampled
every rho/4, a loiter, a fixed heading, and a planned mission of random
go_next legs with arrival detection, the mission simulator's inner loop),
17 m/s, rho = 50 m, dt = 0.1 s. Wall-clock time, single thread; run on an idle
machine when the figures matter.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from iterplan.simulators.fixedwing import FixedWingModel
from runtime import dubins_reference as ref
from runtime.motion import ArrivalDetector, plan_path
from runtime.vehicle import Pose

SPEED, RHO, DT = 17.0, 50.0, 0.1


def long_path(steps: int) -> np.ndarray:
    """Waypoints of chained random Dubins legs long enough for ``steps`` steps."""
    rng = np.random.default_rng(0)
    pose, points, length = (0.0, 0.0, 0.0), [], 0.0
    while length < SPEED * DT * steps * 1.1:
        end = (pose[0] + rng.uniform(-800, 800), pose[1] + rng.uniform(-800, 800), rng.uniform(-3, 3))
        leg_length, word, params = ref.shortest_path(pose, end, RHO, ref.CSC_WORDS)
        points.append(ref.sample_word(pose, word, params, RHO, RHO / 4)[:-1, :2])
        pose, length = end, length + leg_length
    return np.vstack(points)


def time_mode(setup, steps: int, repeat: int, on_step=None) -> float:
    best = math.inf
    for _ in range(repeat):
        model = setup()
        t0 = time.perf_counter()
        model.advance(steps * DT, DT, on_step)
        best = min(best, time.perf_counter() - t0)
    return steps / best


def mission_rate(steps: int, repeat: int) -> float:
    """go_next legs to random targets, plan + follow + ArrivalDetector every step."""
    best = math.inf
    for _ in range(repeat):
        rng = np.random.default_rng(1)
        model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
        done = 0
        t0 = time.perf_counter()
        while done < steps:
            target = (model.pose.x + rng.uniform(-600, 600), model.pose.y + rng.uniform(-600, 600))
            path = plan_path(model.pose, target, RHO, (0.0, math.pi))
            model.follow(path.extended(3 * RHO))
            detector = ArrivalDetector(target, 25.0, heading=(0.0, math.pi))
            prev = [model.pose.x, model.pose.y, model.pose.heading]
            count = [0]

            def on_step(m, prev=prev, detector=detector, count=count):
                count[0] += 1
                p = m.pose
                hit = detector.update(prev, (p.x, p.y, p.heading))
                prev[0], prev[1], prev[2] = p.x, p.y, p.heading
                return hit

            model.advance(path.length / SPEED + 60.0, DT, on_step)
            done += count[0]
        best = min(best, time.perf_counter() - t0)
    return steps / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    waypoints = long_path(args.steps)

    def following():
        model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
        model.follow(waypoints)
        return model

    def loitering():
        model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
        model.loiter((300.0, 0.0), 2 * RHO)
        return model

    def heading():
        model = FixedWingModel(Pose(0.0, 0.0, 0.0), SPEED, RHO)
        model.fly_heading(2.0)
        return model

    rows = [
        ("follow (Dubins legs, waypoints every rho/4)", time_mode(following, args.steps, args.repeat)),
        ("loiter (radius 2 rho)", time_mode(loitering, args.steps, args.repeat)),
        ("heading", time_mode(heading, args.steps, args.repeat)),
        ("mission legs: plan + follow + ArrivalDetector", mission_rate(args.steps, args.repeat)),
    ]
    print(f"FixedWingModel, {SPEED} m/s, rho {RHO} m, dt {DT} s, {args.steps} steps, best of {args.repeat}\n")
    print("| mode | steps/s | simulated hours per wall second |")
    print("|---|---:|---:|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} | {rate * DT / 3600:.1f} |")


if __name__ == "__main__":
    main()
