# Paper Table 1 with the documented choices for what it omits: the defaults of
# every case (a case file lists only what it changes). ROS 2 parameter file:
#   ros2 run drillstring plant_node --ros-args --params-file config/paper_table1.yaml
/drillstring/plant:
  ros__parameters:
    J_r: 2122.0      # turntable inertia [kg*m^2]
    J_b: 581.0       # BHA inertia [kg*m^2]
    k: 654.0         # string torsional stiffness [N*m/rad]
    c: 232.0         # string torsional damping [N*m*s/rad]
    c_r: 325.0       # drilling-fluid damping at the turntable [N*m*s/rad]
    c_b: 38.64       # not in the paper: Fig. 4 steady state, 10000/27.5 - 325 [N*m*s/rad]
    W_ob: 97347.0    # weight on bit [N]
    R_b: 0.155       # bit radius [m]
    mu_sb: 0.8       # static friction coefficient
    mu_cb: 0.5       # Coulomb friction coefficient
    D_v: 1.0e-06     # zero-velocity band [rad/s]
    gamma: 0.5       # not in the paper: Stribeck decay (Fig. 2 period, Fig. 13 friction level)
    v_f: 1.0         # not in the paper: Stribeck reference velocity [rad/s]
    drive_mode: torque        # torque | velocity
    torque_nm: 10000.0        # open-loop motor torque [N*m] (paper section 3: 10 kN*m)
    velocity_rad_s: 5.0       # open-loop turntable velocity [rad/s] (paper section 3.2)
    rate_hz: 100.0            # publication/control rate [Hz]
    max_step_s: 0.01          # longest integration sub-step [s]
    clock_mode: realtime      # realtime | lockstep
    real_time_factor: 1.0
    command_timeout_s: 0.5    # [s]
    command_fallback: zero    # zero | hold
    max_torque_nm: 50000.0    # [N*m]
/drillstring/pid:
  ros__parameters:
    K_p: 15.0                 # [N*m*s/rad] eq. 22
    K_i: 35.0                 # [N*m/rad]
    K_d: 12.0                 # [N*m*s/rad]
    setpoint_rad_s: 12.0      # desired bit speed Omega [rad/s]
/drillstring/run:
  ros__parameters:
    duration_s: 100.0
    controller: none
    description: "Paper Table 1, constant 10 kN*m turntable torque"
