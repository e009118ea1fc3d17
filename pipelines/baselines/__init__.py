"""Model-free baselines on the same task, for the sample-efficiency benchmark (issue 7)."""

from pipelines.baselines.efficiency import (
    ALGORITHMS,
    baseline_job,
    gps_curve,
    run_efficiency,
    steps_to,
    write_efficiency,
)

__all__ = ["ALGORITHMS", "baseline_job", "gps_curve", "run_efficiency", "steps_to",
           "write_efficiency"]
