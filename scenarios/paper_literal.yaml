# The paper's rig read literally: no counterbalance on the passive support, so
# the cylinders carry platform, payload and pistons (about 217 N each at the
# home pose). With the paper's k2 = 0.047 V/N, cylinder 1 needs about 10.2 V
# just to hold still, past the +-10 V valve range (NOTES section 8).
name: paper_literal
rig:
  support:
    counterbalance_force_N: 0.0
