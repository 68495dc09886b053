"""Sensors: what the vehicle can measure (the forward-looking sonar, the altimeter, the
navigation sensors and their estimator) and the random numbers of their noise."""
