"""The DP graph's contract (names, QoS, conversions), node plumbing and diagnostics, shared by the node packages."""
