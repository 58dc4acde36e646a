# The keys every turn network takes (giwt.models.nets.TurnNet): the mini-VGG encoder of
# each local map and the direction mapper. The model files compose this and add their own.
in_channels: 2
map_size: ${sensor.map_size}
encoder_channels: [8, 16, 32]   # mini-VGG widths of the three blocks
feature_dim: 128                # F
mapper_hidden: 16
