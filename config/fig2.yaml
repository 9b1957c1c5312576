# Fig. 2: time history of the turntable and bit angles (stick-slip with a ~6 s period).
#   drillstring simulate fig2      ros2 launch drillstring drillstring.launch.py case:=fig2
# Chosen drive: prescribed turntable velocity 5 rad/s (the input of the paper's section 3.2).
# The paper's section 3 says "input torque 10 kN"; in this model a constant 10 kN*m gives only
# transient stick-slip: the static twist 10000/654 = 15.3 rad gives T_eb = 10 kN*m < T_sb =
# 12071 N*m, the bit breaks away only through the dynamic overshoot of the wind-up, and after a
# few cycles (period 6.34 s) it stays stuck with the turntable at rest.  The 5 rad/s velocity drive
# sustains a 6.27 s cycle (paper: ~6 s).  The period depends on gamma/v_f (0.5 s/rad, see
# docs/model.md); the torque variant: drillstring simulate fig2 --set drive_mode=torque
/drillstring/plant:
  ros__parameters:
    drive_mode: velocity
    velocity_rad_s: 5.0
/drillstring/run:
  ros__parameters:
    duration_s: 100.0
    controller: none
    description: "Fig. 2: stick-slip, turntable velocity prescribed at 5 rad/s"
