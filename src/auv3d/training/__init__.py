"""Training: PPO curriculum training, presets and the Ray sweep (which evaluates
each trial with `auv3d.analysis`)."""
