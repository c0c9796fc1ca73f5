# Thrust set-point for every thruster, sent by the allocator to the actuators.

# Stamp of the control step that produced this command; frame_id is the body frame.
std_msgs/Header header

# Thruster names, one entry per thruster, in configuration order.
string[] names

# Commanded thrust [N], one entry per thruster in configuration order
# (same order and length as names). Sign follows each thruster's direction.
float64[] force
