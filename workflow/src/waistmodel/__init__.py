"""waistmodel: motion capture of waist twisting to a per-patient waist model, a smooth training
trajectory for a cable-driven parallel waist rehabilitation robot, and the robot's cable schedule.

Method: Li, Zi, Sun, Zhao, "Smooth Trajectory Planning for a Cable Driven Parallel Waist
Rehabilitation Robot Based on Rehabilitation Evaluation Factors", CJME 36:96 (2023).
"""

# the one definition of the version (pyproject.toml reads it); a literal, so that no process pays
# for importlib.metadata at start-up
__version__ = "0.1.0"

__all__ = ["__version__"]
