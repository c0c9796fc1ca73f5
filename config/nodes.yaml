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

/**/navigation:
  ros__parameters:
    noise:
      position_std: 0.0                 # m, std of north/east measurement noise; 0: pass-through
      heading_std_deg: 0.0              # deg, std of heading noise
      velocity_std: 0.0                 # m/s, std of surge/sway velocity noise
      yaw_rate_std_deg_s: 0.0           # deg/s, std of yaw-rate noise
      seed: 0                           # seed of the noise generator (runs are repeatable)

/**/motion_controller:
  ros__parameters:
    # controller_file: my/controller.yaml   # gains (Table 1), or auto: true for rules (22)-(25); default: the installed one
    stop_time: 0.0                      # s of sim time from which no demand is computed; 0: never
    # open_loop: {t: [...], X: [...], Y: [...], N: [...]}   # optional (s, N, N, N m): bypass the loops and
    #   demand these forces, each from its time (identification; dp-run sets it from a scenario's open_loop:)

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
