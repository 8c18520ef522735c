"""Shipped world files (polygon TOML), chosen by name with `world.scenario`."""
