"""Vehicles that stand in for the real one: a kinematic fixed-wing and a MAVLink ArduPlane simulator."""
