"""Imported first by the local pool's fork server (`backends.PRELOAD`), in that process: it
ends when the sweep that started it ends, kill -9 too (Linux: `backends.death_signal`), and
so does every worker it forked, each of which ends with its parent (`backends._die_with`).
Without this, the workers of a killed sweep would keep the fork server alive, and it them:
each worker holds the server's liveness pipe open."""

from opnav.experiments.sweep.backends import death_signal

death_signal()
