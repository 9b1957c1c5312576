# Fig. 12-14: the paper's PID (eq. 22) drives the turntable torque.
#   ros2 launch drillstring drillstring.launch.py case:=fig12
/drillstring/plant:
  ros__parameters:
    drive_mode: torque
    torque_nm: 0.0            # no torque until the controller answers
/drillstring/pid:
  ros__parameters:
    K_p: 15.0
    K_i: 35.0
    K_d: 12.0
    setpoint_rad_s: 12.0
/drillstring/run:
  ros__parameters:
    duration_s: 150.0
    controller: pid
    description: "Fig. 12-14: PID K_p=15, K_i=35, K_d=12, Omega=12 rad/s"
