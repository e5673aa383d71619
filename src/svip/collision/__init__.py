"""Collision geometry and queries with python-fcl: the arms' meshes from the MuJoCo model, the
table, and objects as perceived (shapes fitted to their clouds)."""

from svip.collision.robot import RobotGeometry
from svip.collision.shapes import Shape, fit_box, fit_cylinder
from svip.collision.world import CollisionWorld

__all__ = ["CollisionWorld", "RobotGeometry", "Shape", "fit_box", "fit_cylinder"]
