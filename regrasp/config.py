"""Run config of the regrasping pipeline: frozen dataclasses filled from configs/regrasp.yaml."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from envs.regrasp_world import EpisodeConfig
from gps.reps import BASELINES
from gps.utils.config import ConfigError, from_dict, to_dict
from regrasp.sthmp import STHMPConfig

__all__ = ["ADJUSTMENT_AXES", "EXPLORATIONS", "OTHER_MODALITIES", "TARGETS", "DistillConfig",
           "MDGPSConfig", "ObjectSettings", "REPSRunConfig", "RegraspConfig", "SearchConfig",
           "check_modalities"]

EXPLORATIONS = ("parameter", "action")
"""How a regrasp policy explores: in its weights (the seed's) or in its adjustment."""

ADJUSTMENT_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
"""The components of a 6-D grasp adjustment, in order (hand frame)."""

OTHER_MODALITIES = ("fingers", "wrench")
"""The non-tactile modalities a policy may read (:attr:`REPSRunConfig.modalities`): finger
joint positions and wrist force-torque. Hand orientation is left out: it reads the box's
yaw only because the box always stands at one yaw (``docs/regrasp-rounds.md``, round 9)."""

TARGETS = ("teachers", "undo", "mixed", "search")
"""What the combined policy's network is fitted to (:attr:`DistillConfig.targets`)."""


@dataclass(frozen=True)
class ObjectSettings:
    """Physical properties chosen per object for a 40–60 % failure rate (seed 001 §V-A)."""

    mass: float = 0.3
    """Kilograms."""
    grip_force: float = 16.0
    """Newtons per finger."""
    friction: float = 0.5
    """Lateral friction of the object."""


@dataclass(frozen=True)
class REPSRunConfig:
    """Episodic REPS for one object's linear regrasp policy (seed 001 §IV, seed 000 §3.2)."""

    epsilon: float = 1.0
    """KL bound per update."""
    updates: int = 4
    """Policy updates."""
    samples_per_update: int = 100
    """Regrasps per update."""
    max_regrasps: int = 3
    """Regrasps per failed grasp."""
    components: int = 5
    """PCA components of the ST-HMP features (the policy's inputs)."""
    init_std: tuple[float, ...] = (0.003, 0.003, 0.002, 0.03, 0.03, 0.15)
    """Initial std of each output's weights (x, y, z m; roll, pitch, yaw rad) per unit input
    (whitened inputs: an adjustment's std is √components times this, ~0.7 cm and 0.34 rad
    of yaw for 5; ten times the grasp noise made almost every first regrasp fail)."""
    min_std: float = 1e-3
    """Floor added to the covariance diagonal (relative to init_std²)."""
    exploration: str = "parameter"
    """``parameter``: a Gaussian over the 30 weights (seed 001 §IV-B); ``action``: Gaussian
    noise on the adjustment and a weighted-regression update (contextual REPS), see
    :class:`~regrasp.policy.LinearRegraspPolicy`."""

    bias: bool = False
    """Affine policy ``W [φ; 1]``, 36 weights: a constant adjustment becomes learnable
    (False: the seed's 30-weight linear map; :class:`~regrasp.policy.LinearRegraspPolicy`)."""

    modes: int = 1
    """Modes of a mixture policy (``exploration: action`` only): each regrasp draws a mode,
    then its adjustment; several modes can hold solutions that one Gaussian would average,
    such as the box's turn by +45° or −45° (:class:`~regrasp.policy.MixtureRegraspPolicy`).
    1: one linear-Gaussian policy, the seed's."""

    reuse: int = 1
    """Batches each update's weighted fit reads: this update's and the ``reuse − 1`` before
    it. Those samples were drawn by earlier policies, so the KL bound holds to the mixture of
    the policies that drew them (PoWER reuses earlier rollouts alike, Kober & Peters 2009).
    More samples per fit steady the map's rows at no extra simulation. 1: each batch once,
    the seed's."""

    baseline: str = "none"
    """Contextual value baseline of the REPS weights (:func:`~gps.reps.value_features`):
    ``linear`` or ``quadratic`` in the policy's inputs. Each regrasp then counts by how much
    better it did than the grasps whose features resemble its own, so grasps that most
    adjustments recover (small errors) stop outweighing those that only a good adjustment
    recovers. ``none``: the seed's weights, ``exp(R/η)``."""

    mean_prior: float = 0.0
    """ρ, the old map's weight in each update's regression (``exploration: action``, one
    mode): the MAP fit under a Gaussian prior centred on it,
    :func:`~gps.reps.reps_linear_gaussian_update`. The REPS weights sum to 1 and the inputs
    are whitened, so ρ = 1 counts the old map as much as the batch and each update moves the
    map about 1/(1 + ρ) of the way to the batch's fit: a map of many weights gathers its
    columns over several batches instead of carrying the last one's noise. 0: the seed's fit."""

    modalities: tuple[str, ...] = ()
    """Other modalities the policy reads after its ``components`` tactile inputs, of
    :data:`OTHER_MODALITIES`: a whitened PCA of their temporally pooled frames
    (:class:`~regrasp.model.ModalityPCA`), ``modality_components`` inputs more. Still a
    linear map, on wider inputs; the wrist reads roll, pitch and the ball's height
    (``docs/regrasp-rounds.md``, round 24). ``()``: the seed's tactile inputs."""
    modality_components: int = 5
    """PCA components of ``modalities`` (unused without them)."""

    @property
    def inputs(self) -> int:
        """The policy's input count: ``components`` (+ ``modality_components``)."""
        return self.components + (self.modality_components if self.modalities else 0)

    def __post_init__(self) -> None:
        check_modalities("reps", self.modalities, self.modality_components)
        if self.baseline not in BASELINES:
            raise ValueError(f"reps.baseline must be one of {BASELINES}, got {self.baseline!r}")
        if self.reuse < 1:
            raise ValueError(f"reps.reuse must be >= 1 (batches per fit), got {self.reuse}")
        if self.exploration not in EXPLORATIONS:
            raise ValueError(f"reps.exploration must be 'parameter' or 'action', got "
                             f"{self.exploration!r}")
        if self.modes < 1:
            raise ValueError(f"reps.modes must be >= 1, got {self.modes}")
        if self.mean_prior < 0:
            raise ValueError(f"reps.mean_prior must be >= 0, got {self.mean_prior}")
        if self.mean_prior > 0 and (self.exploration != "action" or self.modes > 1):
            raise ValueError(f"reps.mean_prior={self.mean_prior} needs reps.exploration="
                             f"'action' and reps.modes=1 (it is a prior on one map's "
                             f"regression), got {self.exploration!r} and {self.modes}")
        if self.modes > 1 and self.exploration != "action":
            raise ValueError(f"reps.modes={self.modes} needs reps.exploration='action' (a "
                             "mixture's modes are fitted by weighted regression), got "
                             f"{self.exploration!r}")


def check_modalities(section: str, modalities: tuple[str, ...], components: int) -> None:
    """Refuse unknown or repeated ``modalities`` and a PCA of fewer than one component."""
    bad = [m for m in modalities if m not in OTHER_MODALITIES]
    if bad:
        raise ValueError(f"{section}.modalities: {bad} not among {list(OTHER_MODALITIES)}")
    if len(set(modalities)) != len(modalities):
        raise ValueError(f"{section}.modalities names one twice: {list(modalities)}")
    if modalities and components < 1:
        raise ValueError(f"{section}.modality_components must be >= 1, got {components}")


@dataclass(frozen=True)
class DistillConfig:
    """The combined policy: a 20-20-6 tanh network distilled from the linear ones (seed 000)."""

    components: int = 20
    """PCA components of the network's input (and fitted for every grasp model)."""
    hidden: int = 20
    """Tanh hidden units (20 → 546 weights with 20 inputs and 6 outputs)."""
    validation_fraction: float = 0.2
    """Share of the transfer set held out for early stopping."""
    test_fraction: float = 0.2
    """Share held out to report the fit (never seen by either fitter)."""
    iterations: int = 20000
    """Most Adam steps (TorchPolicyOpt)."""
    learning_rate: float = 3e-3
    """Adam learning rate."""
    patience: int = 2000
    """Adam steps without a better validation loss before stopping."""
    lm_max_nfev: int = 200
    """Most residual evaluations of Levenberg–Marquardt."""
    lm_validation_interval: int = 3
    """Residual evaluations of LM between two validation checks."""
    lm_patience: int = 6
    """Validation checks without a better validation error before LM stops (MATLAB
    ``trainlm``'s ``max_fail``, the seed's early stopping; 0: never stop early)."""
    standardize_targets: bool = True
    """Fit each output divided by its std (``fit_standardized``): equal weight for the
    translations (metres) and rotations (radians). False: the seed's raw squared error."""
    fitter: str = "adam"
    """The fitter whose network becomes the combined policy: ``adam`` or ``lm``."""
    training_objects: tuple[str, ...] = ("cylinder", "box", "ball")
    """Objects whose policies are distilled (the novel object stays unseen)."""
    teacher_inputs: bool = False
    """The network also reads each teacher's own ``reps.components`` policy inputs (its grasp
    model applies to any grasp): 20 + 3 × 5 inputs, 846 weights. False: the 20 general
    features alone, the seed's 546 weights."""
    modalities: tuple[str, ...] = ()
    """Other modalities the network reads after its 20 general features, as
    :attr:`REPSRunConfig.modalities` does for a teacher: ``modality_components`` more inputs
    of the general grasp model. ``()``: the seed's tactile inputs."""
    modality_components: int = 5
    """PCA components of ``modalities`` (unused without them)."""
    targets: str = "teachers"
    """What the network is fitted to. ``teachers``: each failed grasp's own object's linear
    policy's correction (seed 000 §3.3). ``undo``: the exact hand-frame undo of the grasp's
    error (:func:`~regrasp.probe.undo_adjustment`), which only the simulator knows: a
    privileged teacher, as GPS's local controllers see the full state that the global policy
    does not. It measures what the student could reach with a perfect teacher; it is not the
    seed's method and needs no trained policies. ``mixed``: the undo's
    ``undo_components``, the teachers' corrections for the others (a privileged teacher
    where an error has one answer, a reward-trained one where several work: the box's
    turns, round 10). ``search``: each failed grasp's own local search around its teacher
    (``gps regrasp search``, :mod:`regrasp.search`), paid by the REPS reward in the
    simulator: GPS's per-condition local policies, read from ``search_data``."""
    undo_components: tuple[str, ...] = ADJUSTMENT_AXES
    """The components taken from the undo: with ``targets: undo`` the others are zero
    (:func:`~regrasp.probe.partial_undo`) and not fitted, with ``mixed`` they are the
    teachers'; ``teachers`` ignores it."""
    transfer_data: dict[str, str] = field(default_factory=dict)
    """Per training object, the data set folder (under the data root) whose failed grasps
    make its part of the transfer set; an object not named here uses its training data set.
    The teachers can be queried on any grasp, so a larger collection of the same object
    gives a larger transfer set at no training cost (seed 000 §3.3 had 3351 examples)."""
    search_data: tuple[str, ...] = ("search",)
    """Folders (under the data root) of ``gps regrasp search``'s results, one sub-folder per
    training object (``targets: search``). Several folders (searches of the same grasps,
    e.g. MDGPS's iterations) are fitted as one: each grasp's tries side by side, centred on
    the first folder's prior (:func:`~regrasp.search.merge_searches`)."""
    ensemble: int = 1
    """Distillations averaged into the combined policy: K networks, each with its own split
    and initial weights (seeds ``seed``, ``seed + 1``, …), whose mean output is one network
    of 20·K tanh units (:meth:`~regrasp.distill.TanhNet.average`). It averages out the
    spread of single distillations (round 18: 1–2 points sd; four averaged held within
    1.4 points of their members' mean). 1: the seed's one network of 546 weights."""
    seed: int | None = None
    """Seed of the transfer set's train / validation / test split and of the network's
    initial weights; None: the run's ``seed``. Another value re-draws only the distillation
    (the grasp models, whose dictionary the run's seed also draws, stay the same), to measure
    how far a combined policy's success spreads over distillations of one teacher set."""
    search_centre: str | None = None
    """A combined policy file whose corrections centre the choice among each grasp's tries
    (:func:`~regrasp.search.search_targets`): MDGPS's step towards the global policy, re-using
    the tries. None: the search's priors."""

    @property
    def uses_teachers(self) -> bool:
        """Whether distilling reads the trained linear policies: ``teachers``, ``mixed``."""
        return self.targets in ("teachers", "mixed")

    @property
    def undo_dims(self) -> tuple[int, ...]:
        """Indices of ``undo_components`` in the 6-D adjustment."""
        return tuple(ADJUSTMENT_AXES.index(a) for a in self.undo_components)

    def __post_init__(self) -> None:
        check_modalities("distill", self.modalities, self.modality_components)
        if self.targets not in TARGETS:
            raise ValueError(f"distill.targets must be one of {list(TARGETS)}, got "
                             f"{self.targets!r}")
        bad = sorted(set(self.undo_components) - set(ADJUSTMENT_AXES))
        if bad or not self.undo_components:
            raise ValueError(f"distill.undo_components: {bad or 'none'} given; name one or "
                             f"more of {list(ADJUSTMENT_AXES)}")
        if not self.uses_teachers and self.teacher_inputs:
            raise ValueError("distill.teacher_inputs reads the teachers' grasp models, which "
                             f"distill.targets: {self.targets} does not load; set one of them "
                             "only")
        if not self.search_data:
            raise ValueError("distill.search_data: name one or more folders of searches")
        if self.search_centre and self.targets != "search":
            raise ValueError(f"distill.search_centre centres the search's targets; it needs "
                             f"distill.targets: search, got {self.targets!r}")
        if self.ensemble < 1:
            raise ValueError(f"distill.ensemble must be >= 1 (networks averaged), got "
                             f"{self.ensemble}")
        unknown = sorted(set(self.transfer_data) - set(self.training_objects))
        if unknown:
            raise ValueError(f"distill.transfer_data names {unknown}, which are not in "
                             f"distill.training_objects {list(self.training_objects)}")


@dataclass(frozen=True)
class SearchConfig:
    """Per-grasp local search around a prior correction (``gps regrasp search``)."""

    samples: int = 8
    """Adjustments tried per failed grasp: the prior itself and ``samples - 1`` around it."""
    std: tuple[float, ...] = (0.0067, 0.0067, 0.0045, 0.067, 0.067, 0.335)
    """Std of the Gaussian around the prior (x, y, z m; roll, pitch, yaw rad): REPS's initial
    exploration, √5 · ``reps.init_std``, where the teachers' learned ones have shrunk to 1-3 mm."""
    chunk: int = 20
    """Failed grasps per result file (the unit a killed search resumes from)."""

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise ValueError(f"search.samples must be >= 1 (the prior), got {self.samples}")
        if len(self.std) != len(ADJUSTMENT_AXES) or min(self.std) < 0:
            raise ValueError(f"search.std must be 6 values >= 0 ({list(ADJUSTMENT_AXES)}), "
                             f"got {list(self.std)}")
        if self.chunk < 1:
            raise ValueError(f"search.chunk must be >= 1, got {self.chunk}")


@dataclass(frozen=True)
class MDGPSConfig:
    """Mirror-descent GPS over the teachers (``gps regrasp mdgps``, :mod:`regrasp.mdgps`)."""

    iterations: int = 2
    """Search-and-distil iterations: the first searches around the teachers, each later one
    around the last student. On the shipped teachers the second lifted the combined policy
    and a third added nothing on fresh grasps (rounds 20–21)."""

    def __post_init__(self) -> None:
        if self.iterations < 1:
            raise ValueError(f"mdgps.iterations must be >= 1, got {self.iterations}")


@dataclass(frozen=True)
class RegraspConfig:
    """The whole regrasping run."""

    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Base episode; ``object``, ``mass``, ``grip_force`` and ``friction`` come per object."""
    objects: dict[str, ObjectSettings] = field(default_factory=dict)
    """Per-object physics; an object absent here uses ``ObjectSettings()``."""
    features: STHMPConfig = field(default_factory=STHMPConfig)
    """ST-HMP sizes."""
    antisymmetric_share: float = 0.4
    """Share of the policies' PCA inputs that are odd under the gripper's mirror symmetry
    (:mod:`regrasp.model`): 2 of 5, 8 of 20. 0 is the seed's plain PCA."""
    odd_window: float = 1.0
    """Share of the sensing window, from its start, that the odd features read
    (:mod:`regrasp.model`); 1 reads all of it."""
    reps: REPSRunConfig = field(default_factory=REPSRunConfig)
    """Policy search."""
    object_reps: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per object, the ``reps`` keys whose values differ from ``reps`` for that object's
    search (:meth:`reps_for`), e.g. ``{ball: {min_std: 0.3}}``: one object's teacher can use
    a setting that helps it without changing the others. ``components`` cannot differ (the
    combined policy and the probes read one input count for every teacher)."""
    distill: DistillConfig = field(default_factory=DistillConfig)
    """Distillation into the combined policy."""
    search: SearchConfig = field(default_factory=SearchConfig)
    """Per-grasp local search (``distill.targets: search``)."""
    mdgps: MDGPSConfig = field(default_factory=MDGPSConfig)
    """Search-and-distil iterations (``gps regrasp mdgps``)."""
    seed: int = 0
    """Seed of dictionary learning, CV splits and policy sampling."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.antisymmetric_share < 1.0:
            raise ValueError(f"antisymmetric_share must be in [0, 1), got "
                             f"{self.antisymmetric_share}")
        if not 0.0 < self.odd_window <= 1.0:
            raise ValueError(f"odd_window must be in (0, 1], got {self.odd_window}")
        for name, changes in self.object_reps.items():
            if not isinstance(changes, dict):
                raise ValueError(f"object_reps.{name} must be a mapping of reps keys, got "
                                 f"{changes!r}")
            if "components" in changes:
                raise ValueError(f"object_reps.{name}.components: every teacher reads "
                                 f"reps.components ({self.reps.components}) inputs; set it "
                                 "in reps")
            try:
                self.reps_for(name)
            except ConfigError as err:  # as a ValueError, so that load_yaml names the file
                raise ValueError(str(err)) from None

    def reps_for(self, name: str) -> REPSRunConfig:
        """The REPS settings of object ``name``: ``reps`` with ``object_reps[name]`` on top."""
        changes = self.object_reps.get(name)
        if not changes:
            return self.reps
        return from_dict(REPSRunConfig, {**to_dict(self.reps), **changes},
                         prefix=f"object_reps.{name}")

    def with_reps(self, name: str, **changes: Any) -> RegraspConfig:
        """This config with ``changes`` to object ``name``'s REPS settings (over its own)."""
        return dataclasses.replace(self, object_reps={
            **self.object_reps, name: {**self.object_reps.get(name, {}), **changes}})

    def episode_for(self, name: str) -> EpisodeConfig:
        """The episode config of object ``name``."""
        s = self.objects.get(name, ObjectSettings())
        if isinstance(s, dict):  # from_dict keeps dict values plain
            s = ObjectSettings(**s)
        return dataclasses.replace(self.episode, object=name, mass=s.mass,
                                   grip_force=s.grip_force, friction=s.friction)
