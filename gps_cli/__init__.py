"""The ``gps`` command line: glue between the simulator-free core (``gps``), ``envs`` and ``models``."""
