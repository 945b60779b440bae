"""The robot loop (``waistmodel track``, ``waistmodel export-ros2``): a recorded run of the robot
checked against its cable schedule, and a schedule handed to ROS 2.

Modules: :mod:`~waistmodel.track.readers` (the schedule and the controller log, CSV or ROS 2 bag),
:mod:`~waistmodel.track.rosbag` (ROS 2 bags with ``rosbags``: JointState logs, JointTrajectory
exports), :mod:`~waistmodel.track.align` (the offset of a recording),
:mod:`~waistmodel.track.platform` (the lab registered by the frame markers, the platform pose per
frame),
:mod:`~waistmodel.track.compare` (errors, refusals, the forward-kinematics residual, the verdict),
:mod:`~waistmodel.track.figure` (the Fig. 12-style figure), :mod:`~waistmodel.track.runs` (the
runs sheet and the runs' results layout) and :mod:`~waistmodel.track.stage` (``run_track``,
``run_export_ros2``: paths, provenance, the command line's text). Importing this package imports
none of them.
"""

__all__: list[str] = []
