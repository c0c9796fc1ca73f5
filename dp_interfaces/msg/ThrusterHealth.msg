# Thruster health as accommodated by the allocator (published transient-local,
# so a late joiner gets the current state).

# Time of the last change; frame_id is the body frame.
std_msgs/Header header

# Thruster names, in configuration order.
string[] names

# Health mask, one entry per thruster in configuration order (true = in use).
bool[] healthy

# True when the healthy thrusters still span surge, sway and yaw (rank 3).
bool fully_actuated
