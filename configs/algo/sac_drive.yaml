# DRIVE's agent: the `agent` group picks it (sac_rae, its ablations, reinforce). The default learner.
name: sac_drive
