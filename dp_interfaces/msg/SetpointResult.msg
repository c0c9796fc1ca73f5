# The motion controller's answer to every set-point, taken or refused (dp/controller/setpoint_result,
# transient-local). dp/controller/setpoint carries only the taken ones, as before.

# The stamp and frame of the set-point answered (as sent), so that a sender finds its own answer.
std_msgs/Header header

# The set-point as sent: n [m], e [m], psi [rad] (NED).
float64[3] eta_ref

# True when the controller now holds it; false when refused.
bool accepted

# "" when taken; else why it was refused (e.g. "outside the geofence: ...", "not finite").
string reason

# Where it came from: "topic" (dp/setpoint) or "action" (dp/goto).
string source
