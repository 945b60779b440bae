"""Stage 7, cables: the four-cable robot's file, kinematics, tension distribution, the cable
schedule and its checks against the robot's limits (``waistmodel cables``)."""
