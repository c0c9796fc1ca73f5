# Thruster health as accommodated by the allocator (published transient-local,
# so a late joiner gets the current state).

# Time of the last change; frame_id is the body frame.
std_msgs/Header header

# Thruster names, in configuration order.
string[] names

# Health mask, one entry per thruster in configuration order (true = in use).
bool[] healthy

# Effectiveness per thruster in configuration order: 1 healthy, 0 removed (failed or
# stuck), e in (0, 1) a degraded thruster used as B diag(e). From the fault manager: the
# accommodated value; from the simulator (/dp/sim/thruster_failure): the physical one.
float64[] effectiveness

# True when the healthy thrusters still span surge, sway and yaw (rank 3).
bool fully_actuated
