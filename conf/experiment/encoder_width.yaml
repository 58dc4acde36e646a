# @package _global_
# Encoder width ablation: the mini-VGG channel widths.
#   python -m giwt.train -m +experiment=encoder_width model=giwt,cnn data=ds4
trainer:
  group: encoder_width
hydra:
  sweeper:
    params:
      model.encoder_channels: "[4,8,16],[8,16,32],[16,32,64]"
