"""opnav: learning robot navigation by operant conditioning, as swappable plugins."""

__version__ = "0.1.0"
