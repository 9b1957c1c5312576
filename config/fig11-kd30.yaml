# Fig. 11: derivative-gain study of the paper's PID (eq. 21), K_d = 30 N*m*s/rad with K_p = 15,
# K_i = 35, Omega = 12 rad/s.  Chosen: the same 150 s horizon as fig12.yaml.
/drillstring/plant:
  ros__parameters:
    drive_mode: torque
    torque_nm: 0.0            # no torque until the controller answers
/drillstring/pid:
  ros__parameters:
    K_p: 15.0
    K_i: 35.0
    K_d: 30.0
    setpoint_rad_s: 12.0
/drillstring/run:
  ros__parameters:
    duration_s: 150.0
    controller: pid
    description: "Fig. 11: PID K_p=15, K_i=35, K_d=30, Omega=12 rad/s"
