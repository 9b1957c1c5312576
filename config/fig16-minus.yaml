# Fig. 16: robustness of the paper's PID (eq. 22) to a perturbed c.  The paper gives no
# perturbation size: chosen -20 % of Table 1 as a constant (static) change, c = 185.6 (Table 1: 232).
# The companion case fig16 is the opposite sign.  Gains and horizon as fig12.yaml.
/drillstring/plant:
  ros__parameters:
    c: 185.6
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
    description: "Fig. 16: PID of eq. 22 with c = 185.6 (-20 % of Table 1)"
