# A 12 m DP workboat (surface vehicle): a test vehicle far from the paper's,
# slow (T_v = 8 s in surge), heavy and with wind data. Not from the paper.
model:
  surge:
    T_v: 8.0          # s, open-loop surge velocity time constant (m_u = 8000 kg, d_u = 1000 N s/m)
    K_v: 0.001        # (m/s)/N, open-loop surge velocity gain
  sway:
    T_v: 10.0         # s, open-loop sway velocity time constant (m_v = 16000 kg, d_v = 1600 N s/m)
    K_v: 0.000625     # (m/s)/N, open-loop sway velocity gain
  yaw:
    mass: 150000.0    # kg m^2, yaw inertia including added inertia
    damping: 30000.0  # N m s/rad, linear yaw damping (T_v = 5 s, K_v = 3.33e-5 (rad/s)/(N m))

# Four fixed thrusters in an X: x = +-5 m, y = +-2 m, outward diagonals.
thrusters:
  - name: bow_port          # identifier used by services and scenario files
    x: 5.0                  # m, forward of the origin
    y: -2.0                 # m, to starboard of the origin (negative: port)
    direction_deg: -45.0    # deg, thrust direction from forward toward starboard
    lower: -2000.0          # N, lower force limit L
    upper: 2000.0           # N, upper force limit U
  - name: bow_starboard     # identifier used by services and scenario files
    x: 5.0                  # m, forward of the origin
    y: 2.0                  # m, to starboard of the origin
    direction_deg: 45.0     # deg, thrust direction from forward toward starboard
    lower: -2000.0          # N, lower force limit L
    upper: 2000.0           # N, upper force limit U
  - name: stern_port        # identifier used by services and scenario files
    x: -5.0                 # m, forward of the origin (negative: aft)
    y: -2.0                 # m, to starboard of the origin (negative: port)
    direction_deg: -135.0   # deg, thrust direction from forward toward starboard
    lower: -2000.0          # N, lower force limit L
    upper: 2000.0           # N, upper force limit U
  - name: stern_starboard   # identifier used by services and scenario files
    x: -5.0                 # m, forward of the origin (negative: aft)
    y: 2.0                  # m, to starboard of the origin
    direction_deg: 135.0    # deg, thrust direction from forward toward starboard
    lower: -2000.0          # N, lower force limit L
    upper: 2000.0           # N, upper force limit U

allocation:
  weights: [1.0, 1.0, 1.0, 1.0]   # diagonal of W in (9), one per thruster, > 0
  max_condition: 1.0e4            # largest condition number of B accepted as fully actuated

# Fossen's simple wind model at zero speed:
# tau_wind = -q [c_x A_F cos g, c_y A_L sin g, c_n A_L L sin 2g], q = 1/2 1.225 V_w^2, g = beta_w - psi.
wind:
  area_frontal: 10.0      # m^2, projected area above water seen from ahead, A_F
  area_lateral: 25.0      # m^2, projected area above water seen from the side, A_L
  length: 12.0            # m, length overall, L
  c_x: 0.6                # dimensionless, surge wind force coefficient
  c_y: 0.8                # dimensionless, sway wind force coefficient
  c_n: 0.1                # dimensionless, yaw wind moment coefficient
