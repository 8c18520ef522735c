"""Named run configurations (`opnav run --config NAME`): `paper`, the paper's method as it
wrote it, and `oc-nav`, the fewest changes that make it navigate. examples/ links to them."""
