# Paper experiment 3 (§4): as experiment 1 with stern_port failed from t = 0 and accommodated (B, B-dagger swapped).
# The paper gives no current, step size or sample time; these are ours and are the
# same in all four experiments: a 0.5 m/s current toward 20 deg, and a step of
# 20 m north, 20 m east and 90 deg of heading, far beyond what 4 x 150 N can do quickly.
name: paper-3-fault-aw
duration: 200.0          # s of simulated time
control_rate: 20.0       # Hz, controller and allocator step
sim_substeps: 10         # RK4 steps of the plant per control step
anti_windup: true        # false: alpha forced to 1 (paper experiments 2 and 4)
current: {speed: 0.5, direction_deg: 20.0}   # m/s and deg; NED direction the water flows toward
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0,  n: 0.0,  e: 0.0,  psi_deg: 0.0}    # position hold
  - {t: 20.0, n: 20.0, e: 20.0, psi_deg: 90.0}   # simultaneous surge, sway and yaw step
faults:                  # from the first control step at or after t (s) the thruster gives 0 N;
  - {t: 0.0, thruster: stern_port, accommodate: true}  # accommodate: B and B-dagger swapped from that step
vehicle: ../vehicle.yaml        # vehicle model and thrusters, relative to this file
controller: ../controller.yaml  # Table 1 gains as printed
