# Fig. 10: integral-gain study of the paper's PID (eq. 21), K_i = 60 N*m/rad with K_p = 15,
# K_d = 12, Omega = 12 rad/s.  Chosen: the same 150 s horizon as fig12.yaml (the paper does not
# give its "calculation time"); whether a gain "settles" means |omega - 12| <= 0.3 rad/s for
# bit and turntable from some time on until the end of that horizon.
/drillstring/plant:
  ros__parameters:
    drive_mode: torque
    torque_nm: 0.0            # no torque until the controller answers
/drillstring/pid:
  ros__parameters:
    K_p: 15.0
    K_i: 60.0
    K_d: 12.0
    setpoint_rad_s: 12.0
/drillstring/run:
  ros__parameters:
    duration_s: 150.0
    controller: pid
    description: "Fig. 10: PID K_p=15, K_i=60, K_d=12, Omega=12 rad/s"
