"""The ``gps`` command line: glue between the core (``gps``), ``envs`` and ``models``."""
