# The four-cable waist rehabilitation robot: geometry, drive train and limits (docs/robot.md).
# Checked against workflow/schemas/robot.schema.json by the workflow and by `waistmodel cables`.
# Units: mm, s, rad, N, kg. Axes: the subject frame (X anterior, Y to the subject's left, Z up),
# origin at the platform's home position (the standing pelvis centre projected onto the platform).
#
# !!! ASSUMPTION !!! The paper does not publish the robot's geometry. The points below are the
# default geometry of docs/robot.md (a 500 x 600 mm plate inside a 900 x 1500 mm frame, horizontal
# cables in two layers so that crossing cables never touch; every cable is 832.2 mm long at home).
# Replace them with the real robot's MEASURED geometry and set geometry_status to "measured";
# until then every cable schedule is reported as computed on an assumed geometry.
geometry_status: assumed

# a_i: frame exit points (the fixed pulley or eyelet where cable i leaves the frame), cables 1-4
frame_points_mm:
  - [-450.0, -750.0, 60.0]
  - [-450.0, 750.0, 60.0]
  - [450.0, 750.0, 120.0]
  - [450.0, -750.0, 120.0]

# b_i: attachment points of cable i on the platform, platform frame at yaw 0 (= subject axes)
platform_points_mm:
  - [250.0, -300.0, 60.0]
  - [250.0, 300.0, 60.0]
  - [-250.0, 300.0, 120.0]
  - [-250.0, -300.0, 120.0]

# The values below are plausible defaults chosen for this project, not measured: replace them too.
platform_mass_kg: 20.0        # the moving plate and its carriage
patient_mass_kg: 100.0        # heaviest patient the robot is rated for (whole mass: conservative)

# External horizontal wrench on the platform (the patient's feet pushing on it), a box: every
# tension set must stay within tension_N at all eight corners of this box.
external_wrench:
  fx_N: [-50.0, 50.0]
  fy_N: [-50.0, 50.0]
  mz_Nm: [-10.0, 10.0]        # moment about the vertical axis through the platform origin

tension_N: [20.0, 600.0]      # every cable stays taut (>= min) and below its safe load (<= max)

# Drive train of each cable: helical-groove drum, gearbox, encoder on the motor shaft
drum_radius_mm: 30.0
groove_pitch_mm: 3.0          # axial advance per drum turn (a 2 mm cable)
gear_ratio: 10.0              # motor turns per drum turn
encoder_counts_per_rev: 4096  # counts per motor turn (after quadrature)

# Limits the schedule is checked against before it is written
cable_length_mm: [600.0, 1100.0]   # shortest and longest free cable length the drums allow
max_cable_speed_mm_s: 300.0
max_cable_accel_mm_s2: 2000.0
control_rate_hz: 1000.0       # servo rate of the controller; the schedule's rate must divide it

# Cable model (docs/robot.md). Guide pulleys: with pulley_radius_mm r > 0 each frame point
# a_i above is the CENTRE of a guide pulley with a vertical axis, and every cable must be horizontal
# (a_i and b_i at one height, as here). The cable from the winch meets pulley i at the entry angle
# phi_i (about a_i, degrees from +X towards +Y), runs round it in the sense pulley_wrap[i] (seen from
# above: ccw or cw) and leaves towards the platform at the tangent point; the wrap r*beta counts in
# the cable length. 0 = the point model: the cable leaves at a_i (today's default).
pulley_radius_mm: 0.0
# Entry angles and senses for winches along the frame's back (cables 1, 2) and front (3, 4) sides,
# a wrap of about 124 degrees at home with r = 20 mm; used only when pulley_radius_mm > 0.
pulley_entry_deg: [180.0, 180.0, 0.0, 0.0]
pulley_wrap: [ccw, cw, ccw, cw]

# Cable stretch: E*A of one cable (N). The lengths above are stretched lengths; the drums pay out
# the unstretched l / (1 + f/EA). null = rigid cables (about 2e5 N for a 2 mm steel wire rope).
cable_axial_stiffness_N: null

# Clearance between cables: the smallest 3-D distance between any two cable segments (leaving point
# to attachment) over the schedule, minus cable_diameter_mm, must be >= min_cable_clearance_mm
# (null = reported, not enforced; a limit needs the diameter). The default geometry's two layers
# (z = 60 and 120 mm) keep crossing cables 60 mm apart.
cable_diameter_mm: 2.0
min_cable_clearance_mm: 20.0

# Motion-capture markers for checking a recorded run (`waistmodel track --platform-trial`): labels as
# the capture names them -> [x, y, z] mm. On the platform in the platform frame (= the robot frame at
# home); on the frame in the robot frame (at least three, not in a line: they register the capture's
# lab frame to the robot). ASSUMED positions (plate corners, frame posts): measure the real ones.
platform_markers_mm:
  PLT_FR: [230.0, -280.0, 150.0]
  PLT_FL: [230.0, 280.0, 150.0]
  PLT_BL: [-230.0, 280.0, 150.0]
  PLT_BR: [-230.0, -280.0, 150.0]
  PLT_C: [100.0, 0.0, 180.0]
frame_markers_mm:
  FRM_BR: [-500.0, -800.0, 300.0]
  FRM_BL: [-500.0, 800.0, 300.0]
  FRM_FL: [500.0, 800.0, 400.0]
  FRM_FR: [500.0, -800.0, 400.0]
