"""Named run configurations (`opnav run --config NAME`): `paper`, the paper's method as it
wrote it; `oc-nav`, the fewest changes that make it navigate; `neural-q`, a deep Q-network
on the percept in place of the paper's learning core (an ablation). examples/ links to them."""
