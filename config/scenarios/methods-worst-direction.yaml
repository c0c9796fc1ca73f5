# Allocation comparison, case 3: the step whose demand points where the methods differ most.
# For the paper's X layout the scaled set {tau : L <= B† tau <= U} reaches only 2/3 of the
# attainable set along (±1, ±1, ±1) in authority-normalised units (X / 424 N, Y / 424 N,
# N / 84.9 N m): there direct allocation gives 1.5x the force. With the Table 1 gains the
# first demand after a step is K_p P e_p, and 1 m of n or e weighs as much as 4.3 deg of psi,
# so a step of 10 m north, 10 m east and 45 deg points (within a few degrees) along
# (+1, +1, +1): half of experiment 1's step, saturating for about 4 s instead of 10 s.
name: methods-worst-direction
duration: 100.0          # s of simulated time (settled after about 35 s)
control_rate: 20.0       # Hz, controller and allocator step
sim_substeps: 10         # RK4 steps of the plant per control step
anti_windup: true        # false: alpha forced to 1 (paper experiments 2 and 4)
current: {speed: 0.5, direction_deg: 20.0}   # m/s and deg; NED direction the water flows toward (as in the paper runs)
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0,  n: 0.0,  e: 0.0,  psi_deg: 0.0}    # position hold
  - {t: 20.0, n: 10.0, e: 10.0, psi_deg: 45.0}   # the step along the worst direction
vehicle: ../vehicle.yaml        # vehicle model and thrusters, relative to this file
controller: ../controller.yaml  # Table 1 gains as printed
