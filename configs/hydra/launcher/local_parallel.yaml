# Run a sweep's jobs in parallel on this machine: drive-train -m hydra/launcher=local_parallel seed=0,1,2
# Needs the optional extra: pip install -e ".[sweep]" (hydra-joblib-launcher).
defaults:
  - joblib
n_jobs: 2
