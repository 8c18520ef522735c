"""Ablation sweeps: a base run, factors, seeds and a design (`opnav sweep`, docs/sweeps.md).

- `design`: the sweep file, expanded into points and runs, every config resolved up front;
- `backends`: where runs execute (`serial`, `local` process pool, `ray`);
- `engine`: skip finished runs, dispatch the rest, write every result in the parent;
- `aggregate`: mean and 95% t interval per point over seeds.
"""
