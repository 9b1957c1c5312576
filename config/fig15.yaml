# Fig. 15: robustness of the paper's PID (eq. 22) to a perturbed J_r.  The paper gives no
# perturbation size: chosen +20 % of Table 1 as a constant (static) change, J_r = 2546.4 (Table 1: 2122).
# The companion case fig15-minus is the opposite sign.  Gains and horizon as fig12.yaml.
/drillstring/plant:
  ros__parameters:
    J_r: 2546.4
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
    description: "Fig. 15: PID of eq. 22 with J_r = 2546.4 (+20 % of Table 1)"
