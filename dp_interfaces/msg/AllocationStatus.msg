# Diagnostic snapshot of one control-allocation step.

# Stamp of control step k; frame_id is the body frame.
std_msgs/Header header

# Control step index k.
uint64 step

# Thruster names, one entry per thruster, in configuration order.
string[] names

# Scaling factor alpha in (0, 1]: tau_d = alpha * tau_uc.
float64 alpha

# Unconstrained generalised force demanded by the controller
# (force [N] in x/y, torque [N m] about z; body frame).
geometry_msgs/Wrench tau_uc

# Constrained (scaled) demand tau_d = alpha * tau_uc [N / N m], body frame.
geometry_msgs/Wrench tau_d

# Allocated thrust [N], one entry per thruster in configuration order.
float64[] force

# Health mask, one entry per thruster in configuration order (true = available).
bool[] healthy

# True when anti-windup feedback (tau_d into the integrator filter) is active.
bool anti_windup

# True when the demand had to be scaled, i.e. alpha < 1.
bool saturated

# Number of inputs dropped so far because they were non-finite or invalid.
uint32 rejected_inputs

# True when the real-time watchdog commanded zero thrust.
bool watchdog_tripped

# Pseudo-inverse B-dagger in use, row-major, shape n_thrusters x 3
# (rows: thrusters in configuration order; columns: surge, sway, yaw).
float64[] b_pinv
