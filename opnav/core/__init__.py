"""The framework: interfaces, specs, hooks, registry, config, runner and run records."""
