"""The world: the QPMI path, obstacles and scenarios (levels, test scenarios, TOML)."""
