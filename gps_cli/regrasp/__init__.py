"""``gps regrasp``: collect grasp data, evaluate the stability predictor (seed 001 Table I).

Subcommands:
    collect    random grasps of one object into a chunked, resumable data set folder
    predictor  5-fold CV accuracy of the ST-HMP + linear SVM predictor per modality
    train      an object's grasp model and REPS regrasp policy, with its learning curve
    search     per failed grasp, a local search around its teacher (GPS's local policies)
    mdgps      search and distil in turn, each search around the last student (MDGPS)
    distill    the combined network from the trained policies (Adam via TorchPolicyOpt, LM)
    eval       seed 000 Table 1: success after 0-3 regrasps and after 1 combined regrasp
    compare    two evaluations of the same grasps, grasp by grasp (McNemar's exact test)
    spread     Table 1's cells over replicated evaluations, two sets by Welch's t-test
    replicate  distil with several seeds, evaluate each combined policy, and their spread
    replicate-teacher  train one teacher with several seeds, evaluate each, and their spread
    probe      how much of the grasp error the features carry (linear and nonlinear ceilings)
    curves     learning curves of several policy folders in one PNG
"""

from gps_cli.regrasp.commands import run
from gps_cli.regrasp.parser import add_arguments

__all__ = ["add_arguments", "run"]
