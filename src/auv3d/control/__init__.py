"""Classical control: the LOS + PID autopilot.

It sits below the environments because v1's residual actions are built on its PID law; the
runtime of learned policies needs the environment's observation layout and sits above them
(`auv3d.policies`)."""
