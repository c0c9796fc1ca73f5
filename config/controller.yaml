# Motion controller gains of Table 1, exactly as printed.
# auto: true instead derives them from the vehicle model with rules (22)-(25)
# (then omit 'gains').
auto: false            # true: derive K_p, T_I, P from T_v, K_v with rules (23)-(25)
beta: 0.2              # rule (23) T_I = beta T_v, used when auto: true; 0 < beta < 1
rho: 0.99              # rule (25) P = rho / T_v, used when auto: true; 0 < rho < 1
check_stability: true  # refuse gains that violate conditions (20), (21), (29) for this vehicle
gains:
  surge:
    K_p: 1718.0        # N s/m, velocity PI proportional gain
    T_I: 0.6077        # s, velocity PI integral time
    P: 0.3258          # 1/s, position loop gain
  sway:
    K_p: 2160.0        # N s/m, velocity PI proportional gain
    T_I: 0.7077        # s, velocity PI integral time
    P: 0.2798          # 1/s, position loop gain
  yaw:
    K_p: 1894.0        # N m s/rad, velocity PI proportional gain
    T_I: 0.2513        # s, velocity PI integral time
    P: 0.7879          # 1/s, position loop gain
