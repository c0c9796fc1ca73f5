# A small inspection vehicle with three fixed thrusters (two aft, one bow
# tunnel) and asymmetric limits: a test vehicle unlike the paper's in layout,
# time constants and limits. Not from the paper. With three thrusters B is
# square: no single failure leaves it fully actuated.
model:
  surge:
    T_v: 1.5          # s, open-loop surge velocity time constant
    K_v: 0.02         # (m/s)/N, open-loop surge velocity gain (d_u = 50 N s/m, m_u = 75 kg)
  sway:
    T_v: 2.2          # s, open-loop sway velocity time constant
    K_v: 0.012        # (m/s)/N, open-loop sway velocity gain (d_v = 83.3 N s/m, m_v = 183 kg)
  yaw:
    T_v: 0.7          # s, open-loop yaw rate time constant
    K_v: 0.05         # (rad/s)/(N m), open-loop yaw rate gain (d_r = 20 N m s/rad, m_r = 14 kg m^2)

thrusters:
  - name: aft_port          # identifier used by services and scenario files
    x: -0.5                 # m, forward of the origin (negative: aft)
    y: -0.3                 # m, to starboard of the origin (negative: port)
    direction_deg: 0.0      # deg, thrust direction from forward toward starboard
    lower: -40.0            # N, lower force limit L (reverse thrust is weaker)
    upper: 60.0             # N, upper force limit U
  - name: aft_starboard     # identifier used by services and scenario files
    x: -0.5                 # m, forward of the origin (negative: aft)
    y: 0.3                  # m, to starboard of the origin
    direction_deg: 0.0      # deg, thrust direction from forward toward starboard
    lower: -40.0            # N, lower force limit L
    upper: 60.0             # N, upper force limit U
  - name: bow_tunnel        # identifier used by services and scenario files
    x: 0.6                  # m, forward of the origin
    y: 0.0                  # m, to starboard of the origin
    direction_deg: 90.0     # deg, thrust direction from forward toward starboard
    lower: -30.0            # N, lower force limit L
    upper: 30.0             # N, upper force limit U

allocation:
  weights: [1.0, 1.0, 1.0]   # diagonal of W in (9), one per thruster, > 0
