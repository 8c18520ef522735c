"""opnav's own components, one module per concept of the paper's Fig. 2 plus the baselines;
they register exactly like third-party plugins (the registry lists them by module name)."""
