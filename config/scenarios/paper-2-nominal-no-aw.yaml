# Paper experiment 2 (§4): as experiment 1 with the anti-windup off (alpha forced to 1).
# The paper gives no current, step size or sample time; these are ours and are the
# same in all four experiments: a 0.5 m/s current toward 20 deg, and a step of
# 20 m north, 20 m east and 90 deg of heading, far beyond what 4 x 150 N can do quickly.
name: paper-2-nominal-no-aw
duration: 200.0          # s of simulated time
control_rate: 20.0       # Hz, controller and allocator step
sim_substeps: 10         # RK4 steps of the plant per control step
anti_windup: false       # false: alpha forced to 1 (paper experiments 2 and 4)
current: {speed: 0.5, direction_deg: 20.0}   # m/s and deg; NED direction the water flows toward
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0,  n: 0.0,  e: 0.0,  psi_deg: 0.0}    # position hold
  - {t: 20.0, n: 20.0, e: 20.0, psi_deg: 90.0}   # simultaneous surge, sway and yaw step
vehicle: ../vehicle.yaml        # vehicle model and thrusters, relative to this file
controller: ../controller.yaml  # Table 1 gains as printed
