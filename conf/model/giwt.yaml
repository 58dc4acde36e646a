# GIWT (SPEC 5): mini-VGG encoder, the GIWT message-passing layer, the direction mapper.
name: giwt
in_channels: 2
map_size: ${sensor.map_size}
r_fov: ${sensor.r_fov}
encoder_channels: [8, 16, 32]   # mini-VGG widths of the three blocks
feature_dim: 128                # F
mapper_hidden: 16
beta: paper                     # SPEC D9: paper|taylor|geometric|none
pos_embedding: true
