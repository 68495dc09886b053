"""Sensors: what the vehicle can measure (today the forward-looking sonar)."""
