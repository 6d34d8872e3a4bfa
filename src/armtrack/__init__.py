"""armtrack: monocular 3D tracking of the human arm, after Di Bernardo, Goncalves and Perona (1996)."""

__version__ = "0.1.0"
