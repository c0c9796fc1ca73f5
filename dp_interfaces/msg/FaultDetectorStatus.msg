# The fault detector's view of every thruster after the data of control step k.

# Stamp of control step k (the data it was computed from); frame_id is the body frame.
std_msgs/Header header

# Control step index k.
uint64 step

# Thruster names, in configuration order.
string[] names

# Feedback residual f_measured - f_expected [N] at step k (0 when not monitored).
float64[] residual

# Test statistic: channel 1's CUSUM [sigma], or channel 2's log-likelihood ratio (motion only).
float64[] statistic

# Estimated efficiency (RLS with forgetting; 1 until excited, 0 for a confirmed failure).
float64[] efficiency

# "ok", "suspect" or "confirmed".
string[] state

# Kind of a confirmed fault: "failed", "stuck" or "degraded" ("" otherwise).
string[] kind

# Control step at which each thruster's state last changed.
uint64[] changed_step

# Inputs dropped so far (NaN, wrong thruster count, stale or missing data); never a detection.
uint32 rejected_inputs

# Confirmed detections so far, and how many the fault manager refused (under-actuated).
uint32 detections
uint32 refused

# The latest accommodation result (fault manager's message), or "".
string last_action
