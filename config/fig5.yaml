# Fig. 5: equal static and dynamic friction coefficients (eq. 18): mu_sb = mu_cb = 0.5,
# constant 10 kN*m turntable torque (paper section 3).  Nothing chosen beyond Table 1 and the
# documented c_b: with mu_sb = mu_cb the Stribeck term vanishes, so gamma/v_f play no role.
/drillstring/plant:
  ros__parameters:
    mu_sb: 0.5
    mu_cb: 0.5
    drive_mode: torque
    torque_nm: 10000.0
/drillstring/run:
  ros__parameters:
    duration_s: 100.0
    controller: none
    description: "Fig. 5: mu_sb = mu_cb = 0.5, constant 10 kN*m"
