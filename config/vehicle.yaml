# The paper's open-frame vehicle (Perez & Donaire, Appendix A and Table 1).
# Table 1 is read with its T_v and K_v columns swapped (see docs/paper.md):
# only that reading agrees with the paper's own tuning rules (23)-(25).
# Per DOF give either T_v and K_v (first-order velocity model (22)), from which
# m = T_v / K_v and d = 1 / K_v, or mass and damping directly.
model:
  surge:
    T_v: 3.0384      # s, open-loop surge velocity time constant
    K_v: 0.0105      # (m/s)/N, open-loop surge velocity gain (d_u = 95.24 N s/m, m_u = 289.4 kg)
  sway:
    T_v: 3.5383      # s, open-loop sway velocity time constant
    K_v: 0.0083      # (m/s)/N, open-loop sway velocity gain (d_v = 120.5 N s/m, m_v = 426.3 kg)
  yaw:
    T_v: 1.2564      # s, open-loop yaw rate time constant
    K_v: 0.0095      # (rad/s)/(N m), open-loop yaw rate gain (d_r = 105.3 N m s/rad, m_r = 132.3 kg m^2)

# Fixed thrusters, in configuration order; this order is the order of every
# per-thruster array in topics, services and files. The X configuration of
# eq. (26): l2 = 0.4 m along the body, l1 = 0.6 m across, outward diagonals.
thrusters:
  - name: bow_port          # identifier used by services and scenario files
    x: 0.4                  # m, forward of the origin (centre of the enclosing box)
    y: -0.6                 # m, to starboard of the origin (negative: port)
    direction_deg: -45.0    # deg, thrust direction in the body x-y plane, from forward toward starboard
    lower: -150.0           # N, lower force limit L
    upper: 150.0            # N, upper force limit U
  - name: bow_starboard     # identifier used by services and scenario files
    x: 0.4                  # m, forward of the origin
    y: 0.6                  # m, to starboard of the origin
    direction_deg: 45.0     # deg, thrust direction from forward toward starboard
    lower: -150.0           # N, lower force limit L
    upper: 150.0            # N, upper force limit U
  - name: stern_port        # identifier used by services and scenario files
    x: -0.4                 # m, forward of the origin (negative: aft)
    y: -0.6                 # m, to starboard of the origin (negative: port)
    direction_deg: -135.0   # deg, thrust direction from forward toward starboard
    lower: -150.0           # N, lower force limit L
    upper: 150.0            # N, upper force limit U
  - name: stern_starboard   # identifier used by services and scenario files
    x: -0.4                 # m, forward of the origin (negative: aft)
    y: 0.6                  # m, to starboard of the origin
    direction_deg: 135.0    # deg, thrust direction from forward toward starboard
    lower: -150.0           # N, lower force limit L
    upper: 150.0            # N, upper force limit U

# Thruster force feedback, published as /dp/sim/thruster_force: the forces that
# acted plus seeded Gaussian noise (the physics always use the true forces).
# A scenario may override noise_std with feedback_noise, seed with feedback_seed
# and present with feedback_present.
feedback:
  present: true     # false: the thrusters report no force (NaN); only motion can reveal a fault
  noise_std: 0.0    # N, std of the noise on each reported force; 0 keeps the paper's runs exact
  seed: 0           # seed of the noise generator (integer >= 0): runs are repeatable

allocation:
  method: scaled                  # allocation strategy: scaled (the paper's alpha, eqs. (16)-(19)), clipped, qp or direct
  weights: [1.0, 1.0, 1.0, 1.0]   # diagonal of W in (9), one per thruster, > 0 (the paper uses W = I); also the qp's |u|_W and direct's minimum-norm choice
  max_condition: 1.0e4            # largest condition number of B accepted as fully actuated (nominal 5.0, one failed 7.1)
  qp:                             # the qp method: min |B u - tau_uc|_Q^2 + epsilon |u|_W^2 subject to L <= u <= U
    Q: [1.0, 1.0, 1.0]            # weights of the surge (1/N^2), sway (1/N^2) and yaw (1/(N m)^2) errors, > 0
    epsilon: 1.0e-6               # weight of |u|_W^2 (1/N^2), > 0: picks the smallest u among equal fits
