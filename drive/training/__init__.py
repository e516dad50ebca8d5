"""The learners, peers on the run skeleton (:mod:`drive.runs`): DRIVE's SAC/REINFORCE agent (``rl``), the
tabular and Stable-Baselines3 learners, the GRU probes, the feature anticipators and saliency pretraining; what
the environment-backed learners share (``env_learner``), and the registry that maps ``algo=`` to a learner."""
