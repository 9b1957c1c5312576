# A 3.5 km string as N torsional elements (model: string, docs/string-model.md): 3300 m of 5" drill
# pipe (4.276" bore, API 5DP 19.5 lb/ft) over 200 m of 6-1/2" x 2-13/16" drill collars, steel
# (G = 79.6 GPa, rho = 7850 kg/m^3: handbook values for drill-string steel), with the paper's bit
# (W_ob, R_b, mu_sb, mu_cb of Table 1) and the paper's turntable inertia and damping as the top drive.
# A stiff speed controller at 5 rad/s: the classic field setting for torsional stick-slip.
#   drillstring simulate ndof-long          drillstring simulate ndof-long --set n_elements=50
#   drillstring compare ndof-long           drillstring run ndof-long
/drillstring/plant:
  ros__parameters:
    model: string
    n_elements: 200
    pipe_length_m: 3300.0
    pipe_od_m: 0.127
    pipe_id_m: 0.1086
    bha_length_m: 200.0
    bha_od_m: 0.1651
    bha_id_m: 0.0714
    G_pa: 79.6e9
    rho_kg_m3: 7850.0
    J_td: 2122.0
    top_damping_nm_s_rad: 325.0
    drive_mode: torque
    torque_nm: 0.0            # no torque until the controller answers
/drillstring/pid:
  ros__parameters:
    setpoint_rad_s: 5.0       # the speed every controller of drillstring compare chases
/drillstring/run:
  ros__parameters:
    duration_s: 120.0
    controller: stiff-pi
    description: "3.5 km string (200 elements), stiff speed controller at 5 rad/s"
