# Allocation comparison, case 4: experiment 1's step on the six-thruster vehicle
# (config/vehicle_six.yaml: asymmetric main propellers, two tunnel thrusters, two
# antiparallel one-way jets). scaled refuses this vehicle (it needs L < 0 < U), so
# only clipped, qp and direct run. Its gains are derived from its own model with
# rules (22)-(25) (config/controller_auto.yaml).
name: methods-six-thrusters
duration: 80.0           # s of simulated time (settled about 30 s after the step)
control_rate: 20.0       # Hz, controller and allocator step
sim_substeps: 10         # RK4 steps of the plant per control step
anti_windup: true        # false: alpha forced to 1 (paper experiments 2 and 4)
current: {speed: 0.5, direction_deg: 20.0}   # m/s and deg; NED direction the water flows toward (as in the paper runs)
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0,  n: 0.0,  e: 0.0,  psi_deg: 0.0}    # position hold
  - {t: 20.0, n: 20.0, e: 20.0, psi_deg: 90.0}   # experiment 1's step
vehicle: ../vehicle_six.yaml         # six thrusters, one-way jets; relative to this file
controller: ../controller_auto.yaml  # gains from the vehicle's model, rules (22)-(25)
