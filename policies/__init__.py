"""Grasp-selection policies with one SB3-style ``predict`` interface (see shared design)."""
