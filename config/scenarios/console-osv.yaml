# The offshore supply vessel held in a current inside a geofence, for the operator console
# (dp-console) and its browser tests: run it in real time and move it from the console.
name: console-osv
duration: 600.0          # s; in real time, wall-clock seconds
control_rate: 10.0       # Hz, controller and allocator step
sim_substeps: 5          # RK4 steps of the plant per control step
anti_windup: true        # false: alpha forced to 1
current: {speed: 0.4, direction_deg: 30.0}   # m/s and deg; NED direction the water flows toward
initial: {n: 0.0, e: 0.0, psi_deg: 0.0}      # m, m, deg; start at rest here
setpoints:               # piecewise constant, each active from its t (s); n, e in m, psi_deg in deg
  - {t: 0.0, n: 0.0, e: 0.0, psi_deg: 0.0}   # hold the start
geofence:                # the controller refuses any set-point outside it
  vertices_ne: [[-60.0, -60.0], [60.0, -60.0], [60.0, 60.0], [-60.0, 60.0]]   # m, NED (n, e) corners
vehicle: ../vessels/osv.yaml         # the offshore supply vessel; relative to this file
controller: ../controller_osv.yaml   # hand-chosen gains, the coupled loop checked at load
