"""Whole-arm collision: link geometry (:mod:`.geometry`), obstacles (:mod:`.shapes`), the
planner's distance formulas (:mod:`.distance`) and the exact check (:mod:`.exact`)."""
from .exact import Clearance, ExactScene, PairClearance
from .geometry import CollisionModel, LinkGeometry, collision_model
from .shapes import Shape

__all__ = ["CollisionModel", "LinkGeometry", "collision_model", "ExactScene", "Clearance",
           "PairClearance", "Shape"]
