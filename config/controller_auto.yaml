# Gains derived at load time from the vehicle's T_v and K_v with rules (22)-(25).
auto: true             # derive K_p = K_pc (24), T_I = beta T_v (23), P = rho / T_v (25)
beta: 0.2              # rule (23), 0 < beta < 1
rho: 0.99              # rule (25), 0 < rho < 1
check_stability: true  # check conditions (20), (21), (29) on the result
