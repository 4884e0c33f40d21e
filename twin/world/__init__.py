"""Worlds: the site (reflectors, plan, wall units, stations) read from validated YAML."""

from twin.world.imperfections import SOURCES, Imperfections, active_sources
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

__all__ = ["SOURCES", "Imperfections", "active_sources",
           "Plan", "Reflector", "RobotConfig", "ScannerConfig", "Station", "SurveyConfig",
           "Unit", "WallConfig", "World", "WorldObject", "load_world"]
