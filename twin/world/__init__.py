"""Worlds: the site (reflectors, plan, wall units, stations) read from validated YAML."""

from twin.world.loader import load_world
from twin.world.schema import (
    Plan,
    Reflector,
    RobotConfig,
    ScannerConfig,
    Station,
    SurveyConfig,
    Unit,
    WallConfig,
    World,
    WorldObject,
)

__all__ = ["Plan", "Reflector", "RobotConfig", "ScannerConfig", "Station", "SurveyConfig",
           "Unit", "WallConfig", "World", "WorldObject", "load_world"]
