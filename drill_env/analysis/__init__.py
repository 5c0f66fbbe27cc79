"""Analysis of the rig: the linearised delay model (roots, stability, reduction,
sampled-data forms) and figures in the manner of the paper."""
