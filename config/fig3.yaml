# Fig. 3: angular acceleration of the bit in the run of Fig. 2 (same inputs as fig2.yaml).
# Chosen drive: prescribed turntable velocity 5 rad/s, as fig2.yaml explains (a constant
# 10 kN*m gives only transient stick-slip in this model).  The paper's peaks (+13.7 / -20.8
# rad/s^2) are reported against the measured ones; they depend on gamma/v_f and on the drive.
/drillstring/plant:
  ros__parameters:
    drive_mode: velocity
    velocity_rad_s: 5.0
/drillstring/run:
  ros__parameters:
    duration_s: 100.0
    controller: none
    description: "Fig. 3: bit angular acceleration of the Fig. 2 run (5 rad/s velocity drive)"
