# Fig. 4: no bit friction (eq. 17, bit off bottom: W_ob = 0), 10 kN*m turntable torque.
/drillstring/plant:
  ros__parameters:
    W_ob: 0.0
    drive_mode: torque
    torque_nm: 10000.0
/drillstring/run:
  ros__parameters:
    duration_s: 100.0
    controller: none
    description: "Fig. 4: frictionless bit, constant 10 kN*m"
