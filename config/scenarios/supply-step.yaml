# Fossen's supply vessel (config/vessels/supply.yaml, coupled M and D) holding
# station in a current, then a set-point step. Its gains come from rules
# (22)-(25) on the per-DOF approximation M_ii / D_ii, and the coupled closed loop
# is checked at load (config/controller_auto.yaml).
name: supply-step
duration: 400.0          # s of simulated time (the vessel's T_v are 12 to 88 s)
control_rate: 10.0       # Hz, controller and allocator step
sim_substeps: 5          # RK4 steps of the plant per control step
anti_windup: true        # false: alpha forced to 1
current: {speed: 0.5, direction_deg: 20.0}   # m/s and deg; NED direction the water flows toward
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0,   n: 0.0,  e: 0.0,  psi_deg: 0.0}    # position hold
  - {t: 100.0, n: 10.0, e: 10.0, psi_deg: 20.0}   # a step of 14 m and 20 deg
vehicle: ../vessels/supply.yaml      # the coupled supply vessel; relative to this file
controller: ../controller_auto.yaml  # gains from the vehicle's model, rules (22)-(25)
