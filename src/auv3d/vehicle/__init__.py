"""The vehicle: rotations, parameters, 6-DOF dynamics, actuators and ocean current.

Imports nothing else from auv3d."""
