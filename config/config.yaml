# waistmodel workflow configuration. Every value here is checked against
# workflow/schemas/config.schema.json when the workflow starts; the package's defaults
# (waistmodel.settings.DEFAULTS) are the same values and a test keeps them in step.

cohort: config/subjects.tsv   # the cohort sheet (one row per trial; a subject's rows of one session are one unit)
raw_root: raw                 # raw marker files must lie inside this folder
robot: config/robot.yaml      # robot geometry and limits
runs: ""                      # runs sheet: robot runs checked against their schedule ("": none;
                              # `make run` on the demo uses config/runs.tsv)

ingest:
  max_gap_s: 0.1              # gaps up to this long: cubic spline fill
  max_rebuild_s: 3.0          # one waist marker missing up to this long: rigid-body rebuild (fill limit)
  lowpass_hz: 6.0             # zero-lag Butterworth cut-off (null: no filtering)
  filter_order_total: 4       # TOTAL order: order/2 per pass, run forward and backward
  standing_radius_mm: 15.0    # standing ends when the pelvis leaves this circle about its start
  min_standing_s: 0.5         # shortest standing phase accepted for the subject frame

model:
  min_cycles: 5               # fewer twisting cycles than this is refused
  point_count_tolerance: 0.25 # N outside median(N) * (1 +- this): incomplete cycle
  r2_min: 0.985               # excessive fitting residual: R^2 below this ...
  rmse_max_fraction: 0.05     # ... or RMSE above this fraction of the amplitude a'
  drift_sigma: 3.0            # centre drift: |a0 - mean| > this many SD
  min_radius_fraction: 0.5    # cycles: phase counts only this far (x median radius) from the centre
  max_reversal_deg: 90.0      # cycles: a phase falling back more than this is not twisting
  max_centre_spread_fraction: 0.15 # warn: kept cycles' centres spread or drift > this x a' (weight shifts)
  min_kept_fraction: 0.5      # model uncertain: fewer kept cycles than this fraction of the complete ones
  max_interval_fraction: 0.1  # model uncertain: a'x or a'y 95 % interval half-width > this x a'
  max_amplitude_mm: 200.0     # implausible for a waist twist (a twist spans 100-300 mm) ...
  max_twist_hz: 1.0           # ... or faster than this many revolutions per second
  max_leg_length_change_mm: 20.0   # trials of one unit are one person: measured H within this,
  max_pelvis_width_change_mm: 15.0 #   pelvis width (bone does not change) within this,
  max_cluster_change_mm: 20.0      #   every waist-marker distance within this (same markers)

plan:
  duration_s: 40.0            # total time T
  kt: 1.0                     # time scale factor k_t = 4 t1 / t2
  h_lo_mm: null               # joint comfort: hip-ankle distance bounds in mm, or null:
  h_hi_mm: null               #   these fractions of the subject's leg length H
  h_lo_fraction: 0.7727272727272727   # 850 / 1100: the paper's bounds for H = 1100 mm
  h_hi_fraction: 1.1363636363636365   # 1250 / 1100
  alpha_max_rad: 0.39269908169872414  # waist comfort: pi/8
  grid_step: 0.01             # (ka, kb) grid step of the factor surfaces
  thigh_fraction: 0.5         # H1 = thigh_fraction * H0, H2 = H0 - H1
  max_speed_mm_s: null        # optional limit on the pelvis speed
  max_accel_mm_s2: null       # optional limit on the pelvis acceleration
  quintic_mode: rest          # p2p quintic comparison: rest (v = a = 0 at via points) or reference

cables:
  control_rate_hz: 1000.0     # rate of the cable schedule

track:                        # a recorded robot run against its schedule (waistmodel track)
  max_cable_error_mm: 10.0    # verdict: |logged - scheduled| paid-out length, any cable (ASSUMED)
  max_platform_error_mm: 10.0 # verdict: platform's distance from its scheduled path (ASSUMED)
  max_gap_periods: 5.0        # a log/trial may skip at most this many sampling intervals
  platform_lowpass_hz: 6.0    # zero-lag low-pass of the captured platform pose (null: none)
  joint_names: [cable1, cable2, cable3, cable4]   # ROS 2 joints of cables 1-4
  joint_states_topic: /joint_states               # JointState topic of a bag log
  trajectory_topic: /joint_trajectory_controller/joint_trajectory  # export-ros2's topic
