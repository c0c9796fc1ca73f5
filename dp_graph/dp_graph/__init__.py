"""The DP graph's contract (names, QoS, conversions), node plumbing and diagnostics, shared by dp_control and dp_sim."""
