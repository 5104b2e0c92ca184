# The simulated robot's defaults (shapegrasp_env/sim/robot_config.py: RobotConfig).
# Every value here equals the dataclass default (a test checks it); copy and edit to override.
# Sources and reasons: docs/robot.md and the READMEs in shapegrasp_env/assets/.
scene:
  timestep: 0.002            # s; implicitfast, stable with the finger servos
  hand_friction: 0.5         # aluminium cover, hand side of hand-object contacts
  hand_object_condim: 4      # torsional friction at the finger contacts
  tripod_adhesion: 1.0       # sticky tripod top on (0 = off)
  hand:
    breakaway_torque: 0.8    # N m on the inner link at which the TorqueSwitch slips
    close_speed: 2.44        # rad/s: 140 deg in ~1 s
    outer_speed: 2.44        # rad/s of the outer link after breakaway
    coupling: 0.3333333333333333   # outer/inner while the clutch holds
    speed_ramp_s: 0.1
    stall_margin: 1.1
    spread_time_s: 0.5       # full 180 deg spread
    spherical_spread: 1.0471975511965976   # 60 deg
    cylindrical_spread: 0.0
    # inner angles (rad) of fingers 1-3 in the spherical preshape: 18.6 deg on fingers 1/2
    # puts all three fingertips 69 mm from where the closing lines meet (docs/robot.md)
    spherical_preclose: [0.3246312408709453, 0.3246312408709453, 0.0]
    cylindrical_preclose: [0.0, 0.0, 0.0]
    close_timeout_s: 2.5
trial:
  approach_offset: 0.1       # m, intermediate pose behind the pre-grasp (paper)
  lift_height: 0.3           # m (paper)
  hold_s: 10.0               # s (paper)
  approach_s: 1.0
  compliant_fraction: 0.2    # last part of the approach with lowered gains
  compliant_scale: 0.01      # stiffness factor of the compliant stage, all directions
  settle_s: 0.2
  via_offsets: [[0.1, 0.0], [0.0, 0.1], [0.05, 0.05]]
  via_s: 0.6
  transit_speed: 0.5
  grasp_settle_s: 0.1
  lift_s: 1.5
  collision_pos_tol: 0.10
  collision_rot_tol: 0.35
  lift_success_fraction: 0.8
  lost_contact_s: 0.25
  check_hz: 20.0
  record: false
  arm:
    control_hz: 100.0
    joint_freq_hz: 2.0
    task_freq_hz: 3.0
    task_rot_freq_hz: 3.0
    damping_ratio: 1.0
    max_joint_speed: [1.5, 1.5, 1.5, 3.0, 3.0, 3.0]
    min_move_s: 0.6
    settle_tol: 0.01
    settle_timeout_s: 1.0
