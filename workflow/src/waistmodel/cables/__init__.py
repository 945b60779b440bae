"""Stage 7, cables: the four-cable robot's file, kinematics, tension distribution, the cable
schedule and its checks against the robot's limits (``waistmodel cables``).

Modules, each building on the ones before it: :mod:`~waistmodel.cables.kinematics` (inverse and
forward kinematics with or without guide pulleys, structure matrix, rates, accelerations, cable
stretch, drum angles, encoder counts), :mod:`~waistmodel.cables.tensions` (the tension
distribution), :mod:`~waistmodel.cables.clearance` (distances between the cables),
:mod:`~waistmodel.cables.robot` (the robot record, its file and its checks),
:mod:`~waistmodel.cables.schedule` (the schedule, its checks, the plan's sampling) and
:mod:`~waistmodel.cables.stage` (``run_cables``: paths, provenance, the command line's text).
Importing this package imports none of them.
"""

__all__: list[str] = []
