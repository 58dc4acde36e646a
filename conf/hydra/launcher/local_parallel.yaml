# Local parallel sweeps with joblib: python -m giwt.train -m hydra/launcher=local_parallel ...
# Each job trains on one thread (trainer.threads), so n_jobs = cores is a good choice.
defaults:
  - joblib
n_jobs: 2
backend: loky
