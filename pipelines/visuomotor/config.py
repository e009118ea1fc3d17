"""The config of a visuomotor MDGPS training run (Beltran-Hernandez et al.): one YAML per policy."""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from configs import config_path
from envs.config import ConditionConfig, PlacementConfig, WorldConfig
from envs.layout import POSTURE, STATE_SLICES, observed_state_dim
from gps.algorithms import AlgorithmConfig, algorithm_names, settings_type
from gps.controllers.initializers import InitLQRConfig
from gps.cost import ActionCostConfig, EndEffectorCostConfig, GraspCostConfig
from gps.dynamics.linear_gaussian import DynamicsConfig
from gps.dynamics.prior import GMMPriorConfig
from gps.traj_opt.optimizer import TrajOptConfig
from gps.traj_opt.step_size import StepSizeConfig
from gps.utils.cluster import usable_cores
from gps.utils.config import apply_overrides, from_dict, read_yaml_mapping
from gps.utils.numerics import resolve_device
from models.cnn_policy import CNNPolicyConfig

if TYPE_CHECKING:
    from pipelines.pretrain.regressor import Pretraining

_EEF = STATE_SLICES["eef"]

__all__ = ["CostConfig", "EvaluationConfig", "NetworkConfig", "PolicyConfig", "RunConfig",
           "StageConfig", "load_run_config", "run_config_from_dict"]


@dataclass(frozen=True)
class CostConfig:
    """Beltran-Hernandez et al. eq. (1)-(2): end-effector distance, torques, final grasp outcome."""

    eef: EndEffectorCostConfig = field(default_factory=lambda: EndEffectorCostConfig(
        start=_EEF.start, size=_EEF.stop - _EEF.start, w_l2=10.0, w_log=1.0, alpha=1e-5,
        final_weight=10.0))
    """Distance of the 3 gripper points to the grasp posture (the state's ``eef`` entries,
    ``envs.layout``)."""
    action: ActionCostConfig = field(default_factory=lambda: ActionCostConfig(w_u=1e-3))
    """Torque penalty ``w_u·‖u‖²`` (Nm²). Beltran-Hernandez et al.'s w_u = 1 is for their own units;
    with Baxter's torques in Nm it would forbid moving, so we scale it down."""
    grasp: GraspCostConfig = field(default_factory=GraspCostConfig)
    """Final-step ``w_g·C_grasp`` (−10 success, +1 failure)."""


@dataclass(frozen=True)
class StageConfig:
    """One training stage: an algorithm, its budget and its settings."""

    algorithm: str = "traj_opt"
    """Registered algorithm name (``traj_opt``, ``mdgps``, ``badmm``, ``pigps``, ``pilqr``,
    ``mdgps_pilqr``, or one a researcher adds; see ``gps.algorithms``)."""
    iterations: int = 15
    """Most iterations of the stage."""
    samples_per_iteration: int = 30
    """Rollouts per iteration, split equally across the conditions."""
    target_success: float | None = None
    """Stop early once every condition's samples reach this success rate (None: never)."""
    step: StepSizeConfig = field(default_factory=StepSizeConfig)
    """KL step and its adaptation bounds."""
    traj_opt: TrajOptConfig = field(default_factory=TrajOptConfig)
    """η search of the LQR C-step."""
    settings: Any = None
    """The algorithm's own settings, read as its settings dataclass (e.g. ``mdgps``:
    ``{sample_on_policy: true}``; unknown keys are errors); None: its defaults."""

    @classmethod
    def config_field_types(cls, data: dict[str, Any]) -> dict[str, Any]:
        """The type ``settings`` is read as: the chosen algorithm's settings dataclass."""
        algorithm = data.get("algorithm", cls.algorithm)
        if not isinstance(algorithm, str):
            raise ValueError(f"algorithm must be a name, got {algorithm!r}")
        return {"settings": settings_type(algorithm) | None}

    def __post_init__(self) -> None:
        if self.algorithm not in algorithm_names():
            raise ValueError(f"unknown algorithm {self.algorithm!r}; registered: "
                             f"{algorithm_names()}")
        expected = settings_type(self.algorithm)
        if self.settings is not None and not isinstance(self.settings, expected):
            raise ValueError(f"settings of algorithm {self.algorithm!r} must be "
                             f"{expected.__name__}, got {type(self.settings).__name__}")
        if self.iterations < 0:
            raise ValueError(f"stage iterations must be >= 0, got {self.iterations}")
        if self.samples_per_iteration < 1:
            raise ValueError(f"samples_per_iteration must be >= 1, got "
                             f"{self.samples_per_iteration}")
        if self.target_success is not None and not 0 <= self.target_success <= 1:
            raise ValueError(f"target_success must be in [0, 1], got {self.target_success}")

    def algorithm_config(self, conditions: int, dynamics: DynamicsConfig,
                         seed: int) -> AlgorithmConfig:
        """The core's :class:`AlgorithmConfig` for ``conditions`` conditions."""
        per_condition = max(1, self.samples_per_iteration // conditions)
        return AlgorithmConfig(samples_per_condition=per_condition, step=self.step,
                               dynamics=dynamics, traj_opt=self.traj_opt,
                               settings=self.settings, seed=seed)


@dataclass(frozen=True)
class NetworkConfig:
    """The CNN's layer sizes (Beltran-Hernandez et al. Fig. 2); input sizes follow from the run."""

    filters: int = 32
    """Filters in each of the three conv layers."""
    fc_units: tuple[int, ...] = (40, 40)
    """Units of the fully connected ReLU layers after the feature points."""
    object_points: bool = True
    """Add the object head (``models.cnn_policy``): the regressor's estimate of the object's
    posture points, from the feature points, joins the fully connected layers' input. False:
    Beltran-Hernandez et al.'s network, feature points and state only."""
    fc_feature_points: bool = True
    """Feed the feature points themselves to the fully connected layers too. False: the image
    reaches them only through the object head's estimate (needs ``object_points``)."""


@dataclass(frozen=True)
class PolicyConfig:
    """The global CNN policy and its S-step."""

    network: NetworkConfig = field(default_factory=NetworkConfig)
    """CNN layer sizes (Beltran-Hernandez et al. Fig. 2)."""
    observe_posture: bool = True
    """Give the policy the planner's grasp posture (Beltran-Hernandez et al.). False: a posture-free
    policy that sees only the image and the robot state and must find the object itself."""
    iterations: int = 4000
    """Adam steps per S-step. With the vision frozen they train only the fully connected
    layers on features encoded once per S-step, about a millisecond each."""
    batch_size: int = 32
    """Time steps per Adam step."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    device: str = "auto"
    """Where the networks train (the S-steps and the regressor): ``auto`` (CUDA when torch
    sees it, else the CPU), ``cpu`` or ``cuda[:N]``. Rollouts run on the CPU."""
    posture_augmentation: bool = True
    """Shift every S-step batch's posture by a random planner error, uniform within
    ``placement.posture_error`` along x and y, on top of the error the rollout had: the
    local controllers' targets do not depend on it, so the policy learns to take the
    object's position from the image (``gps.policy_opt.ObservationShift``)."""
    pretrained_conv: bool = True
    """Initialise the conv layers from the distance regressor (Beltran-Hernandez et al. §III-B)."""
    train_vision: bool = False
    """Let the S-step train the conv layers and the object head too, as Beltran-Hernandez et al.
    fine-tune them. Off: they stay as pretrained, so the object estimate stays an estimate of the
    object (the imitation loss of one S-step's few dozen placements does not keep it one),
    and each S-step encodes its images once instead of at every Adam step."""
    pretrain_images: int = 2000
    """Images of the regressor's data set."""
    pretrain_epochs: int = 60
    """Most regressor training epochs."""
    pretrain_patience: int = 10
    """Stop the regressor's training after this many epochs in which the held-out error fell
    by less than ``pretrain_min_improvement``, keeping the best epoch's weights; 0: train all
    ``pretrain_epochs``."""
    pretrain_min_improvement: float = 0.0
    """Share by which the regressor's held-out error must fall to count as progress."""
    pretrain_targets: Literal["gripper_object", "object", "object_relative"] = "object"
    """What the regressor predicts (``pipelines.pretrain.regressor.TARGETS``):
    ``gripper_object`` (Beltran-Hernandez et al.), ``object`` or ``object_relative``."""
    pretrain_object_colors: Literal["own", "random"] = "random"
    """Colours of the objects in the regressor's images: each its ``own``, or ``random`` per
    image (``DistanceDataConfig.object_colors``)."""
    pretrain_object_scale: tuple[float, float] = (1.0, 1.0)
    """Range of the random size factor of the objects in the regressor's images
    (``DistanceDataConfig.object_scale``); (1, 1): the world's size."""
    pretrain_random_shapes: int = 24
    """Random compound shapes added to the regressor's images, half of which show one of them
    (``DistanceDataConfig.random_shapes``), so that the object estimate holds for shapes the
    primitives do not teach (a lower or irregular object); 0: the three primitives alone."""
    pretrain_random_shape_kind: Literal["compound", "blob", "mixed"] = "compound"
    """Which random shapes (``envs.random_shapes.KINDS``): unions of primitives, blobs of
    convex hulls, or both alternating (``DistanceDataConfig.random_shape_kind``)."""
    pretrain_seed: int | None = None
    """Seed of the regressor's data set and training; None: the run's seed. A comparison of
    algorithms over several seeds sets it, so that every run starts from one regressor and
    the runs differ only in what is compared."""

    def __post_init__(self) -> None:
        for name in ("iterations", "batch_size", "pretrain_images", "pretrain_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"policy.{name} must be >= 1, got {getattr(self, name)}")
        if self.pretrain_patience < 0 or not 0.0 <= self.pretrain_min_improvement < 1.0:
            raise ValueError(f"policy.pretrain_patience must be >= 0 and "
                             f"policy.pretrain_min_improvement in [0, 1), got "
                             f"{self.pretrain_patience} and {self.pretrain_min_improvement}")
        if not self.learning_rate > 0:
            raise ValueError(f"policy.learning_rate must be > 0, got {self.learning_rate}")
        try:
            resolve_device(self.device)
        except ValueError as err:
            raise ValueError(f"policy.device: {err}") from None
        if self.pretrain_random_shapes < 0:
            raise ValueError(f"policy.pretrain_random_shapes must be >= 0, got "
                             f"{self.pretrain_random_shapes}")
        low, high = self.pretrain_object_scale
        if not 0.2 <= low <= high <= 3.0:
            raise ValueError(f"policy.pretrain_object_scale must be 0.2 <= low <= high <= 3, "
                             f"got {self.pretrain_object_scale}")


@dataclass(frozen=True)
class EvaluationConfig:
    """Evaluation of the final global policy on the training conditions."""

    trials: int = 20
    """Noise-free rollouts per condition."""
    placement: PlacementConfig | None = None
    """How each trial places the object and errs in the posture; None: as in training."""
    policy_trials: int = 0
    """After every iteration of a stage with images, also roll the global policy out this
    many times per condition (noise-free, placed as in training) and log its success."""

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"evaluation.trials must be >= 1, got {self.trials}")
        if self.policy_trials < 0:
            raise ValueError(f"evaluation.policy_trials must be >= 0, got {self.policy_trials}")


@dataclass(frozen=True)
class RunConfig:
    """A whole training run: world, conditions, cost, the two stages and the policy."""

    objects: tuple[str, ...] = ("sphere", "cylinder", "cube")
    """Training shapes (Beltran-Hernandez et al. §IV-B); any object name or mesh/URDF path."""
    positions: tuple[tuple[float, float], ...] = ((0.68, -0.50),)
    """Object placements (x, y); conditions are objects × positions."""
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    """How every training rollout places the object around its position and errs in the
    posture the policy observes (the controllers and the cost use the true one)."""
    seed: int = 0
    """Seed of everything random in the run."""
    sampling_workers: int = 0
    """Worker processes, each with a replica of the world, that roll out each iteration's
    samples and the evaluations' trials and render the regressor's data set side by side
    (0: one per CPU core this process may use; 1: all in the training process). The results
    do not depend on it."""
    sampling_pool: str = "local"
    """Where the sampling workers run: ``local`` processes or ``ray`` actors."""
    torch_threads: int = 0
    """Threads of torch's CPU kernels (0: torch's default, the core count). One thread per
    process is faster when other jobs share the cores (a 2-thread CNN step slowed ~5× there)."""
    tensorboard: str | None = None
    """Directory of TensorBoard logs (``pipelines.visuomotor.tensorboard``): the run writes its
    iterations' scalars under ``DIR/<run directory's name>``; None: no TensorBoard log."""
    world: WorldConfig = field(default_factory=WorldConfig)
    """The simulated world."""
    cost: CostConfig = field(default_factory=CostConfig)
    """The cost of eq. (1)-(2)."""
    init: InitLQRConfig = field(default_factory=lambda: InitLQRConfig(dt=0.025, init_var=1.0))
    """Initial controllers: LQR holding the start pose with action variance ``init_var``."""
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    """Dynamics fit with its GMM prior."""
    stage1: StageConfig = field(default_factory=lambda: StageConfig(
        algorithm="traj_opt", iterations=15, target_success=0.5))
    """Pretraining of the local controllers without vision."""
    stage2: StageConfig = field(default_factory=lambda: StageConfig(
        algorithm="mdgps", iterations=3))
    """The CNN policy's stage (MDGPS by default)."""
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    """The global policy."""
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    """Final evaluation."""

    def __post_init__(self) -> None:
        if not self.objects:
            raise ValueError("objects must name at least one training object")
        if not self.positions:
            raise ValueError("positions must hold at least one (x, y)")
        if self.sampling_workers < 0:
            raise ValueError(f"sampling_workers must be >= 0 (0: one per core), got "
                             f"{self.sampling_workers}")
        if self.sampling_pool not in ("local", "ray"):
            raise ValueError(f"sampling_pool must be 'local' or 'ray', got {self.sampling_pool!r}")
        camera = self.world.camera
        if camera.width != camera.height:
            raise ValueError(f"the policy needs a square camera image, got world.camera "
                             f"{camera.width}x{camera.height}")
        if self.torch_threads < 0:
            raise ValueError(f"torch_threads must be >= 0, got {self.torch_threads}")
        if not 0 <= self.seed < 2**32:
            raise ValueError(f"seed must be in [0, 2**32), got {self.seed}")

    @property
    def workers(self) -> int:
        """The worker processes of the run: ``sampling_workers``, or the usable cores for 0."""
        return self.sampling_workers or usable_cores()

    @property
    def pretraining(self) -> Pretraining:
        """The regressor pretraining of this run: data set, epochs, seed, targets, patience."""
        from pipelines.pretrain.data import DistanceDataConfig
        from pipelines.pretrain.regressor import Pretraining

        p = self.policy
        seed = self.seed if p.pretrain_seed is None else p.pretrain_seed
        data = DistanceDataConfig(images=p.pretrain_images, camera=self.world.camera,
                                  seed=seed, object_colors=p.pretrain_object_colors,
                                  object_scale=p.pretrain_object_scale,
                                  random_shapes=p.pretrain_random_shapes,
                                  random_shape_kind=p.pretrain_random_shape_kind)
        return Pretraining(data, p.pretrain_epochs, seed, p.pretrain_targets,
                           p.pretrain_patience, p.pretrain_min_improvement, p.device)

    @property
    def network(self) -> CNNPolicyConfig:
        """The CNN's full config: the layer sizes, the camera's resolution, the state size."""
        net, posture = self.policy.network, self.policy.observe_posture
        return CNNPolicyConfig(filters=net.filters, fc_units=net.fc_units,
                               object_points=net.object_points,
                               fc_feature_points=net.fc_feature_points,
                               image_size=self.world.camera.width,
                               state_dim=observed_state_dim(posture),
                               eef_columns=(_EEF.start, _EEF.stop),
                               posture_columns=(POSTURE.start, POSTURE.stop) if posture
                               else None)

    def conditions(self) -> list[ConditionConfig]:
        """The training conditions, objects × positions."""
        return [ConditionConfig(name, position=pos) for name in self.objects
                for pos in self.positions]

    def with_overrides(self, **changes: object) -> RunConfig:
        """A copy with top-level fields replaced."""
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


def _migrate_legacy_keys(data: dict[str, Any]) -> dict[str, Any]:
    """Move keys of configs written before algorithms had their own settings into place.

    ``stageN.sample_on_policy`` and ``policy.policy_prior`` were MDGPS settings kept in the
    stage and the policy sections; saved run configs and policy files still hold them. A value
    at its old default is dropped; any other moves into the stages' ``settings`` (where the
    algorithm's settings type then accepts or refuses it by name).
    """
    from gps.utils.config import to_dict

    data = dict(data)
    policy = data.get("policy")
    prior: Any = None
    if isinstance(policy, dict) and "policy_prior" in policy:
        policy = dict(policy)
        prior = policy.pop("policy_prior")
        data["policy"] = policy
        default = to_dict(GMMPriorConfig(min_samples_per_cluster=20))
        if prior == default:
            prior = None
    for name in ("stage1", "stage2"):
        stage = data.get(name)
        if not isinstance(stage, dict):
            stage = {}
        stage = dict(stage)
        moved: dict[str, Any] = {}
        if stage.pop("sample_on_policy", False):
            moved["sample_on_policy"] = True
        default = getattr(RunConfig(), name).algorithm if name not in data else "traj_opt"
        algorithm = stage.get("algorithm", default)
        if prior is not None and isinstance(algorithm, str) and algorithm in algorithm_names():
            if "policy_prior" in {f.name for f in dataclasses.fields(settings_type(algorithm))}:
                moved["policy_prior"] = prior
        if moved:
            stage.setdefault("algorithm", algorithm)
            settings = stage.get("settings") or {}
            stage["settings"] = {**moved, **settings} if isinstance(settings, dict) else settings
        if name in data or moved:
            data[name] = stage
    return data


def run_config_from_dict(data: dict[str, Any], source: str | None = None) -> RunConfig:
    """The :class:`RunConfig` of plain data (a YAML file's, or one saved with a run).

    Raises:
        ConfigError: An unknown key or a bad value, named with ``source``.
    """
    return from_dict(RunConfig, _migrate_legacy_keys(data), source=source)


def load_run_config(name: str, overrides: list[str] | tuple[str, ...] = (),
                    seed: int | None = None) -> tuple[RunConfig, Path]:
    """The :class:`RunConfig` of a shipped config or YAML file, with overrides applied.

    Args:
        name: A shipped config's name (``configs/NAME.yaml``) or a YAML path.
        overrides: ``key.sub=value`` overrides, values parsed as YAML.
        seed: Replaces the config's seed if given.

    Returns:
        The config and the file it came from.

    Raises:
        ConfigError: No such config, or a bad key or value (named with the file).
    """
    path = config_path(name)
    data = read_yaml_mapping(path)
    source = str(path)
    if overrides or seed is not None:
        # the file alone first, so that a bad key is blamed on where it came from
        run_config_from_dict(copy.deepcopy(data), source=source)
        apply_overrides(data, list(overrides))
        if seed is not None:
            data["seed"] = seed
        source = f"the command line's --set/--seed (over {path.name})"
    return run_config_from_dict(data, source=source), path
