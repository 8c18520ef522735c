"""The paper's experiments (Sec. IV, Figs. 5-9) over many seeds, and a claim-vs-measured table.

For each variant (`paper`, and `table1-signed` beside it) and each seed, the method trains for
20 rounds on the paper scenario and, separately, on the dense world; the saved policy of the
paper-scenario run is then evaluated greedily, without retraining, on the two transfer worlds
of Fig. 8; APF runs on the paper and dense worlds (Fig. 9). Runs go through the sweep backends
(local process pool by default), so every run is the same as `opnav run` with that seed.

The representative seed of Figs. 7 and 8 is chosen by a rule, not by its result: the seed
whose total number of training steps is the median over seeds (the lower median; ties go to
the smaller seed).

Beside the paper's claims, each named configuration of `run.CONFIGURATIONS` (the paper's and
oc-nav) is measured against its controls (`controls`): its deployed policy, its goal-blind
control, a random policy, moved goals, transfer and the dense world. And Fig. 8 is measured
once more for the tabular method trained over a distribution of worlds instead of the paper
scenario (`distribution`: the named configuration `oc-nav-scale`, 64 robots feeding one Q
table), its saved policy deployed on the same transfer worlds.

One module per stage: `run` (every run of the reproduction, `reproduce`), `stats` (the
numbers the claims quote), `claims` (the claim table, one function per claim of Sec. IV),
`controls` (each named configuration against its controls), `distribution` (Fig. 8 after
training over a distribution) and `render` (the figures,
results.json and the Markdown document).
"""
