"""Named run configurations (`opnav run --config NAME`): `paper`, the paper's method as it
wrote it; `oc-nav`, the fewest changes that make it navigate; `oc-nav-scale`, oc-nav fed by 64 robots
over generated worlds (what `opnav reproduce` deploys on Fig. 8's worlds beside the paper-world
runs); `neural-q`, a deep Q-network on the percept in place of the paper's learning core (an
ablation). examples/ links to them."""
