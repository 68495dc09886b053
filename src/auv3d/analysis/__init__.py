"""Analysis: evaluation over episodes, autopilot rollouts and the figures."""
