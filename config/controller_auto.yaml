# Gains derived at load time from the vehicle's T_v and K_v with rules (22)-(25)
# (for a dp_3dof vessel: its per-DOF approximation M_ii / D_ii, 1 / D_ii).
auto: true             # derive K_p = K_pc (24), T_I = beta T_v (23), P = rho / T_v (25)
beta: 0.2              # rule (23), 0 < beta < 1
rho: 0.99              # rule (25), 0 < rho < 1
check_stability: true  # check the result: conditions (20), (21), (29) and (27)/(28), or a dp_3dof vessel's coupled closed loop
