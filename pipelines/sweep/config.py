"""The sweep file: which runs to train, with which seeds, and which experiments to run."""

from __future__ import annotations

from dataclasses import dataclass, field

from envs.agent import ABLATIONS
from envs.objects import TEST_SET, expand_objects
from pipelines.evaluation.jobs import PlacementOverride
from pipelines.evaluation.robustness import AXES, DEFAULT_OFFSETS

__all__ = ["GeneralizationConfig", "RobustnessConfig", "SweepConfig"]


def _check_ablations(ablations: tuple[str, ...], section: str) -> None:
    bad = [a for a in ablations if a not in ABLATIONS]
    if bad:
        raise ValueError(f"{section}.ablations: unknown ablation {bad[0]!r}; expected one of "
                         f"{list(ABLATIONS)}")


@dataclass(frozen=True)
class GeneralizationConfig:
    """Beltran-Hernandez et al. Table I: every run's policy on every object."""

    objects: tuple[str, ...] = TEST_SET
    """Test objects: names, mesh/URDF files, folders of them or ``.txt`` lists of them
    (``envs.objects.expand_objects``; default: the three primitives and the three novel
    objects)."""
    trials: int = 20
    """Rollouts per policy and object (Beltran-Hernandez et al.: 20)."""
    posture_error: tuple[float, float] = (0.0, 0.0)
    """Half-widths (x, y) of a uniform random posture error per trial, metres."""
    posture_error_yaw: float = 0.0
    """Half-width of a uniform random posture yaw error per trial, degrees."""
    ablations: tuple[str, ...] = ()
    """Also evaluate every policy with each of these withheld (``image``, ``posture``)."""

    def __post_init__(self) -> None:
        _check_ablations(self.ablations, "generalization")
        expand_objects(self.objects)

    def placement(self) -> PlacementOverride:
        """The trials' placement: the policy's training region, this posture error."""
        x, y = self.posture_error
        return PlacementOverride(posture_error=(x, y, self.posture_error_yaw))


@dataclass(frozen=True)
class RobustnessConfig:
    """Beltran-Hernandez et al. Table II: policies under grasp-posture errors."""

    runs: tuple[str, ...] | None = None
    """Which runs (config names) to test; None: all (Beltran-Hernandez et al. test the best two)."""
    objects: tuple[str, ...] = TEST_SET
    """Test objects, as ``generalization.objects``."""
    axes: tuple[str, ...] = ("x",)
    """Error axes: ``x``, ``y`` and ``yaw``."""
    offsets: tuple[float, ...] = tuple(d / 100 for d in DEFAULT_OFFSETS["x"])
    """Errors along x and y, metres (Beltran-Hernandez et al.: 0.005, 0.01, 0.015)."""
    offsets_yaw: tuple[float, ...] = DEFAULT_OFFSETS["yaw"]
    """Errors in yaw, degrees."""
    trials: int = 5
    """Rollouts per test (Beltran-Hernandez et al.: 5)."""
    ablations: tuple[str, ...] = ()
    """Also evaluate every policy with each of these withheld (``image``, ``posture``)."""

    def __post_init__(self) -> None:
        _check_ablations(self.ablations, "robustness")
        expand_objects(self.objects)
        bad = [a for a in self.axes if a not in AXES]
        if bad:
            raise ValueError(f"robustness.axes: unknown axis {bad[0]!r}; expected {sorted(AXES)}")

    def axis_offsets(self, axis: str) -> list[float]:
        """The offsets of ``axis`` in the unit its table shows (``AXES``: cm or degrees)."""
        return list(self.offsets_yaw if axis == "yaw" else (100 * d for d in self.offsets))


@dataclass(frozen=True)
class SweepConfig:
    """Runs (shipped config names or YAML paths) × seeds, then the two experiments."""

    runs: tuple[str, ...] = ("cylinder", "cube", "sphere", "cylinder_cube", "sphere_cylinder",
                             "sphere_cube", "sphere_cylinder_cube")
    """Training configs, by shipped name or path (default: the seven policies of
    Beltran-Hernandez et al.)."""
    seeds: tuple[int, ...] = (0,)
    """Every run is trained once per seed."""
    set: tuple[str, ...] = ()
    """``key=value`` overrides applied to every run (as ``gps train --set``)."""
    generalization: GeneralizationConfig | None = field(default_factory=GeneralizationConfig)
    """Table I; None skips it."""
    robustness: RobustnessConfig | None = field(default_factory=RobustnessConfig)
    """Table II; None skips it."""

    def __post_init__(self) -> None:
        if not self.runs:
            raise ValueError("runs must name at least one training config")
        if not self.seeds:
            raise ValueError("seeds must hold at least one seed")
        if self.robustness is not None and self.robustness.runs is not None:
            unknown = [r for r in self.robustness.runs if r not in self.runs]
            if unknown:
                raise ValueError(f"robustness.runs: {unknown[0]!r} is not one of runs "
                                 f"{list(self.runs)}")
