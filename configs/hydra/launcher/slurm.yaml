# Submit a sweep's jobs to a SLURM cluster: drive-train -m hydra/launcher=slurm seed=0,1,2 agent=sac_rae,sl
# Needs the optional extra: pip install -e ".[sweep]" (hydra-submitit-launcher). Adjust to your cluster.
defaults:
  - submitit_slurm
timeout_min: 240
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 32
