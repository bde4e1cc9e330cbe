"""Batched 2-D worlds of oriented boxes: exact scan / clearance / collision, procedural
worlds (obstacle forest, corridors), user maps, occupancy grids, shortest paths, sampling."""

from cenav.world.corridor import CorridorParams, corridor_world
from cenav.world.forest import ForestParams, obstacle_forest
from cenav.world.io import load_world, save_world
from cenav.world.world import World, concat_worlds

__all__ = [
    "CorridorParams",
    "ForestParams",
    "World",
    "concat_worlds",
    "corridor_world",
    "load_world",
    "obstacle_forest",
    "save_world",
]
