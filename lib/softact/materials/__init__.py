"""Hyperelastic materials without finite elements: Yeoh fits and membrane inflation."""

from softact.materials.yeoh import MODES, YeohFit, fit_yeoh, yeoh_stress

__all__ = ["MODES", "YeohFit", "fit_yeoh", "yeoh_stress"]
