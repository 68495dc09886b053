"""Shared helpers with no physics in them: typed configuration from dicts and TOML."""
