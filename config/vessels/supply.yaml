# Fossen's supply vessel: L = 76.2 m, 6000 t, the linear low-speed DP model of
# Fossen, Sagatun & Sorensen (1996), "Identification of dynamically positioned
# ships", Control Engineering Practice 4(3), 369-376. The matrices are the
# paper's nondimensional "bis" values, as Fossen (2021), Handbook of Marine
# Craft Hydrodynamics and Motion Control, 2nd ed., Wiley, Appendix D, gives
# them. The thrusters are the six of Fossen (2021), Section 11.2.
model:
  kind: dp_3dof          # full M and D (Fossen's relative form in a current)
  bis:                   # M and D below are nondimensional: M = mass T M'' T, D = mass sqrt(g/L) T D'' T, T = diag(1, 1, L)
    L: 76.2              # m, length between perpendiculars (Fossen et al. 1996)
    mass: 6.0e6          # kg, displacement mass (Fossen et al. 1996)
    g: 9.81              # m/s^2, acceleration of gravity
  M:                     # M'' (1): rigid-body plus added mass, rows surge, sway, yaw (Fossen et al. 1996)
    - [1.1274, 0.0, 0.0]
    - [0.0, 1.8902, -0.0744]
    - [0.0, -0.0744, 0.1278]
  D:                     # D'' (1): linear damping, rows surge, sway, yaw; not symmetric (Fossen et al. 1996)
    - [0.0358, 0.0, 0.0]
    - [0.0, 0.1183, -0.0124]
    - [0.0, -0.0041, 0.0308]
  coriolis: false        # the published model is linear: no C(nu_r)
  quadratic_damping: [0.0, 0.0, 0.0]   # N s^2/m^2, N s^2/m^2, N m s^2/rad^2: none in the published model

# Fossen (2021), Section 11.2: thrust K n|n| with K = 3.2 (tunnel) and 31.2 (main)
# N/rpm^2 and |n| <= 250 and 160 rpm: 200 kN per tunnel thruster, 798.7 kN per
# main propeller, each way. Tunnel thrusters push to starboard for positive force.
# Each drive lags by the 1 s propeller-speed time constant of the same vessel in
# Fossen's Python Vehicle Simulator (supply.py, T_n = 1.0 s), taken here as a
# first-order lag of the force; the source gives no rate limit.
thrusters:
  - name: bow_tunnel_1        # the foremost bow tunnel thruster
    x: 30.0                   # m, forward of the origin (the yaw arm of Section 11.2)
    y: 0.0                    # m, on the centre line
    direction_deg: 90.0       # deg, thrust toward starboard
    lower: -200000.0          # N, 3.2 * 250^2 astern of its direction
    upper: 200000.0           # N, 3.2 * 250^2
    time_constant: 1.0        # s, first-order lag of the force (the propeller-speed time constant)
  - name: bow_tunnel_2        # the aft bow tunnel thruster
    x: 22.0                   # m, forward of the origin
    y: 0.0                    # m, on the centre line
    direction_deg: 90.0       # deg, thrust toward starboard
    lower: -200000.0          # N
    upper: 200000.0           # N
    time_constant: 1.0        # s, first-order lag of the force (the propeller-speed time constant)
  - name: stern_tunnel_1      # the forward stern tunnel thruster
    x: -22.0                  # m, aft of the origin (negative)
    y: 0.0                    # m, on the centre line
    direction_deg: 90.0       # deg, thrust toward starboard
    lower: -200000.0          # N
    upper: 200000.0           # N
    time_constant: 1.0        # s, first-order lag of the force (the propeller-speed time constant)
  - name: stern_tunnel_2      # the aftmost stern tunnel thruster
    x: -30.0                  # m, aft of the origin
    y: 0.0                    # m, on the centre line
    direction_deg: 90.0       # deg, thrust toward starboard
    lower: -200000.0          # N
    upper: 200000.0           # N
    time_constant: 1.0        # s, first-order lag of the force (the propeller-speed time constant)
  - name: main_starboard      # the right main propeller
    x: -35.0                  # m, aft of the origin; not in the source (a surge thruster's x does not enter B)
    y: 8.0                    # m, to starboard (the yaw arm of Section 11.2)
    direction_deg: 0.0        # deg, thrust ahead
    lower: -798720.0          # N, 31.2 * 160^2 astern
    upper: 798720.0           # N, 31.2 * 160^2 ahead
    time_constant: 1.0        # s, first-order lag of the force (the propeller-speed time constant)
  - name: main_port           # the left main propeller
    x: -35.0                  # m, aft of the origin; not in the source
    y: -8.0                   # m, to port
    direction_deg: 0.0        # deg, thrust ahead
    lower: -798720.0          # N
    upper: 798720.0           # N
    time_constant: 1.0        # s, first-order lag of the force (the propeller-speed time constant)

feedback:
  present: true     # the thrusters report the force that acted on /dp/sim/thruster_force
  noise_std: 0.0    # N, std of the noise on each reported force
  seed: 0           # seed of the noise generator

allocation:
  method: scaled                            # the paper's alpha scaling, eqs. (16)-(19)
  weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]   # diagonal of W in (9), one per thruster, > 0
  max_condition: 1.0e4                      # largest condition number of B accepted as fully actuated
