"""Gymnasium environments of the paper's three scenarios."""

from shapegrasp_env.envs.shapegrasp import ClutterEnv, ShapeGraspEnv, TableEnv, TripodEnv

__all__ = ["ClutterEnv", "ShapeGraspEnv", "TableEnv", "TripodEnv"]
