"""The ``armtrack`` command line: one module per subcommand, each with ``register``."""
