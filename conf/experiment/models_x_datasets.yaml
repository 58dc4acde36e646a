# @package _global_
# Table I as a Hydra multirun: every model on every dataset.
#   python -m giwt.train -m +experiment=models_x_datasets seed=0,1
trainer:
  group: models_x_datasets
hydra:
  sweeper:
    params:
      model: cnn,sage,gat,giwt
      data: ds1,ds2,ds3,ds4,ds5,ds6
