"""Closed-loop simulation of a configured controller."""

from sns_pin.simulation.path import TaskPath
from sns_pin.simulation.run import simulate
from sns_pin.simulation.trajectory import Trajectory

__all__ = ["TaskPath", "Trajectory", "simulate"]
