# An example over-actuated surface vehicle with six thrusters of three kinds, for
# comparing allocation strategies where the paper's layout cannot: one-way and
# asymmetric limits, coplanar and antiparallel columns of B. A 6 m survey boat:
# two main propellers aft (weaker astern than ahead), a bow and a stern tunnel
# thruster, and two one-way water jets amidships, one to each side.
# Only clipped, qp and direct accept it: scaled needs L < 0 < U (§3.3).
model:
  surge:
    mass: 1200.0       # kg, surge mass including added mass (T_v = m/d = 6.0 s)
    damping: 200.0     # N s/m, linear surge damping
  sway:
    mass: 1800.0       # kg, sway mass including added mass (T_v = 4.0 s)
    damping: 450.0     # N s/m, linear sway damping
  yaw:
    mass: 1500.0       # kg m^2, yaw inertia including added inertia (T_v = 1.67 s)
    damping: 900.0     # N m s/rad, linear yaw damping

# Fixed thrusters, in configuration order (the order of every per-thruster array).
thrusters:
  - name: main_port          # identifier used by services and scenario files
    x: -2.6                  # m, forward of the origin (aft)
    y: -0.6                  # m, to starboard of the origin (port)
    direction_deg: 0.0       # deg, thrust direction from forward toward starboard: ahead
    lower: -250.0            # N, astern limit (a propeller is weaker astern)
    upper: 500.0             # N, ahead limit
  - name: main_starboard     # identifier used by services and scenario files
    x: -2.6                  # m, forward of the origin (aft)
    y: 0.6                   # m, to starboard of the origin
    direction_deg: 0.0       # deg, thrust direction: ahead
    lower: -250.0            # N, astern limit
    upper: 500.0             # N, ahead limit
  - name: tunnel_bow         # identifier used by services and scenario files
    x: 2.4                   # m, forward of the origin
    y: 0.0                   # m, on the centre line
    direction_deg: 90.0      # deg, positive thrust pushes to starboard
    lower: -200.0            # N, push to port
    upper: 200.0             # N, push to starboard
  - name: tunnel_stern       # identifier used by services and scenario files
    x: -1.8                  # m, forward of the origin (aft)
    y: 0.0                   # m, on the centre line
    direction_deg: 90.0      # deg, positive thrust pushes to starboard
    lower: -150.0            # N, push to port (asymmetric duct)
    upper: 180.0             # N, push to starboard
  - name: jet_port           # identifier used by services and scenario files
    x: 0.8                   # m, forward of the origin
    y: -0.9                  # m, to starboard of the origin (port side)
    direction_deg: -90.0     # deg, pushes the hull to port
    lower: 0.0               # N, a jet only pushes
    upper: 120.0             # N, full jet thrust
  - name: jet_starboard      # identifier used by services and scenario files
    x: 0.8                   # m, forward of the origin
    y: 0.9                   # m, to starboard of the origin
    direction_deg: 90.0      # deg, pushes the hull to starboard
    lower: 0.0               # N, a jet only pushes
    upper: 120.0             # N, full jet thrust

allocation:
  method: direct                          # allocation strategy: clipped, qp or direct (scaled refuses one-way jets)
  weights: [1.0, 1.0, 1.0, 1.0, 2.0, 2.0] # diagonal of W in (9), > 0: the jets cost twice as much per newton
  max_condition: 1.0e4                    # largest condition number of B accepted as fully actuated
  qp:                                     # the qp method: min |B u - tau_uc|_Q^2 + epsilon |u|_W^2, L <= u <= U
    Q: [1.0, 1.0, 1.0]                    # weights of the surge (1/N^2), sway (1/N^2) and yaw (1/(N m)^2) errors, > 0
    epsilon: 1.0e-6                       # weight of |u|_W^2 (1/N^2), > 0

# Fossen's simple wind model at zero speed (the same form as test/data/vehicles/workboat.yaml):
# tau_wind = -q [c_x A_F cos g, c_y A_L sin g, c_n A_L L sin 2g], q = 1/2 1.225 V_w^2, g = beta_w - psi.
# A 6 m open survey boat with a small console: plausible figures, not measured ones.
wind:
  area_frontal: 2.5       # m^2, projected area above water seen from ahead, A_F (2.2 m beam x ~1.1 m)
  area_lateral: 5.0       # m^2, projected area above water seen from the side, A_L (6 m x ~0.8 m)
  length: 6.0             # m, length overall, L
  c_x: 0.6                # dimensionless, surge wind force coefficient (bluff bow and console)
  c_y: 0.8                # dimensionless, sway wind force coefficient
  c_n: 0.1                # dimensionless, yaw wind moment coefficient (console forward of amidships)
