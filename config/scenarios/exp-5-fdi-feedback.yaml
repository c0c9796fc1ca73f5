# Experiment 5: the paper's set-point and current, and an unannounced stern_port
# failure 5 s into the step (t = 25 s). This run: fault detection with thruster feedback (channel 1, and channel 2 on the measured forces).
name: exp-5-fdi-feedback
duration: 200.0          # s of simulated time
control_rate: 20.0       # Hz, controller and allocator step
sim_substeps: 10         # RK4 steps of the plant per control step
anti_windup: true        # the paper's anti-windup on
current: {speed: 0.5, direction_deg: 20.0}   # m/s and deg; NED direction the water flows toward (as the paper runs)
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0,  n: 0.0,  e: 0.0,  psi_deg: 0.0}    # position hold
  - {t: 20.0, n: 20.0, e: 20.0, psi_deg: 90.0}   # the paper runs' step
faults:                  # unannounced (no accommodate): only the physics change, nobody tells the fault manager
  - {t: 25.0, thruster: stern_port, kind: failed}  # 0 N from t = 25 s, 5 s into the step
fault_detection: true   # start the fault_detector node
feedback_present: true   # thrusters report their force (2 N noise)
feedback_noise: 2.0      # N, std of the feedback noise (the detector's assumed sigma)
feedback_seed: 5         # seed of that noise
vehicle: ../vehicle.yaml        # vehicle model and thrusters, relative to this file
controller: ../controller.yaml  # Table 1 gains as printed
