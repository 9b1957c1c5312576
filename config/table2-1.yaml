# Table 2, combination 1 (Figs. 6-9): mu_sb = 0.8, mu_cb = 0.5, turntable velocity prescribed at
# 5 rad/s (paper section 3.2: "the input angular velocity of the turntable is set to 5 rad/s").
# Limit-cycle size depends on gamma/v_f (0.5 s/rad, see docs/model.md).
/drillstring/plant:
  ros__parameters:
    mu_sb: 0.8
    mu_cb: 0.5
    drive_mode: velocity
    velocity_rad_s: 5.0
/drillstring/run:
  ros__parameters:
    duration_s: 100.0
    controller: none
    description: "Table 2 combination 1: mu_sb=0.8, mu_cb=0.5, 5 rad/s velocity drive"
