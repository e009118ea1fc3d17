"""The simulator-independent GPS core (controllers, dynamics, costs, LQR, MDGPS).

Subpackages are imported explicitly (``from gps.algorithms import make_algorithm``); the
package itself imports nothing heavy.
"""

__all__: list[str] = []
