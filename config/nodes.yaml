# ROS 2 parameters of every node, for running them by hand:
#   dp-vehicle-sim --ros-args --params-file config/nodes.yaml   (and likewise each node)
#   dp-vehicle-sim --ros-args --params-file config/nodes.yaml -r __ns:=/vessel1   (in a namespace)
# dp-run writes its own file of this shape from a scenario (DIR/params.yaml).
# Keys are /** (every node) and /**/<node> (that node in any namespace), so the
# file applies under any namespace. Paths are relative to the directory the
# node is started in; leave vehicle_file out to use the installed default.
/**:
  ros__parameters:
    # vehicle_file: my/vehicle.yaml     # vehicle model, thrusters and allocation weights; default: the installed config/vehicle.yaml
    control_rate: 20.0                  # Hz, control step rate; t_k = k / control_rate
    lockstep: false                     # true: the simulator owns time (dp-run drives it); false: wall-clock timers

/**/vehicle_sim:
  ros__parameters:
    sim_substeps: 10                    # RK4 steps of the plant per control step
    current:
      speed: 0.3                        # m/s, current speed V_c
      direction_deg: 30.0               # deg, NED direction the water flows toward
    wind:
      speed: 0.0                        # m/s, wind speed; > 0 needs the vehicle file's wind: section
      direction_deg: 0.0                # deg, NED direction the wind comes FROM (clockwise from north)
    initial:
      n: 0.0                            # m, initial north position
      e: 0.0                            # m, initial east position
      psi_deg: 0.0                      # deg, initial heading
    duration: 0.0                       # s, lock-step run length (the state at t_N is the last); 0: no end
    autostart: true                     # real time: step at once; false: wait for run_until (what dp-run sets)
    waves:                              # the sea (needs the vehicle file's wave_drift: and wave_motion:)
      hs: 0.0                           # m, significant wave height; 0: a flat sea
      tp: 9.0                           # s, peak period
      gamma: 3.3                        # JONSWAP peak enhancement factor
      direction_deg: 0.0                # deg, where the waves come from, clockwise from north
      spreading: 0.0                    # cos-2s exponent s; 0: long-crested
      seed: 0                           # seed of the sampled components
      components: 100                   # components sampled (N)
      omega_min: 0.25                   # rad/s, lowest frequency sampled
      omega_max: 2.5                    # rad/s, highest frequency sampled
    sensors:
      publish: false                    # publish the vessel file's sensors on dp/sensors/<name>
      faults: "[]"                      # their timeline, JSON: [{"t": s, "sensor": name, "kind": lost|frozen|jump|ok}]

/**/navigation:
  ros__parameters:
    noise:
      position_std: 0.0                 # m, std of north/east measurement noise; 0: pass-through
      heading_std_deg: 0.0              # deg, std of heading noise
      velocity_std: 0.0                 # m/s, std of surge/sway velocity noise
      yaw_rate_std_deg_s: 0.0           # deg/s, std of yaw-rate noise
      seed: 0                           # seed of the noise generator (runs are repeatable)
    sensors: false                      # navigate by the vessel file's sensors through an observer
    at_sea: false                       # the simulator has waves (passthrough reads dp/sim/wave_motion)
    observer: passthrough               # passthrough, passive or ekf (with sensors: true)
    reference_timeout: 3.0              # s without a delivery after which a sensor is lost
    dead_reckoning_error_s: 30.0        # s of dead reckoning after which it is an ERROR
    gate: 13.8                          # chi-square threshold of the references' consistency test (2 dof)
    prediction_std: 0.5                 # m, the passive observer's assumed prediction error in the test
    heading_prediction_std_deg: 1.0     # deg, the assumed heading prediction error in the heading test
    # passive: {omega0, damping, notch, cutoff, bias_time_constant, velocity_gain, bias_ratio}
    # ekf: {omega0, damping, bias_time_constant, wave_noise, bias_noise, velocity_noise, initial_std}
    #   (meaning and units: docs/at-sea.md; dp-run sets them from a scenario's navigation:)

/**/motion_controller:
  ros__parameters:
    # controller_file: my/controller.yaml   # gains (Table 1), or auto: true for rules (22)-(25); default: the installed one
    stop_time: 0.0                      # s of sim time from which no demand is computed; 0: never
    # open_loop: {t: [...], X: [...], Y: [...], N: [...]}   # optional (s, N, N, N m): bypass the loops and
    #   demand these forces, each from its time (identification; dp-run sets it from a scenario's open_loop:)
    # geofence: {n: [...], e: [...]}    # optional (m, NED): the vertices; a set-point outside is refused
    #   (dp-run sets it from a scenario's geofence:)
    goto:                               # the dp/goto action
      position_tolerance: 0.5           # m, a goal is reached within this distance
      heading_tolerance_deg: 2.0        # deg, and within this heading
      settle_time: 2.0                  # s, held within both for this long
      feedback_rate: 5.0                # Hz of the controller's clock, feedback at most this often

/**/allocator:
  ros__parameters:
    anti_windup: true                   # false: alpha forced to 1 (paper experiments 2 and 4); settable at runtime
    watchdog_timeout: 0.5               # s, real time: zero thrust when dp/tau_uc is older than this
    saturation_warn_time: 2.0           # s, diagnostics: saturation is WARN once alpha < 1 has lasted longer

/**/fault_manager:
  ros__parameters:
    allocator_timeout: 5.0              # s, how long to wait for the allocator to adopt a configuration

/**/visualizer:
  ros__parameters:
    rate: 5.0                           # Hz (wall clock), MarkerArray on 'visualization'; 0: none
    trail_seconds: 30.0                 # s, length of the trail
    current:
      speed: 0.3                        # m/s, drawn as an arrow (give the simulator's)
      direction_deg: 30.0               # deg, NED direction the water flows toward
