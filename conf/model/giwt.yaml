# GIWT (SPEC 5): mini-VGG encoder, the GIWT message-passing layer, the direction mapper.
# The other models compose this file and replace _target_ (and name); a net ignores the
# keys its constructor does not take (giwt.models.build_model_from_cfg logs them).
_target_: giwt.models.nets.GIWTNet
name: giwt
in_channels: 2
map_size: ${sensor.map_size}
r_fov: ${sensor.r_fov}
encoder_channels: [8, 16, 32]   # mini-VGG widths of the three blocks
feature_dim: 128                # F
mapper_hidden: 16
beta: paper                     # SPEC D9: paper|taylor|geometric|none; D11: learned
                                # (the paper's beta times a learnable scalar, init 1)
pos_embedding: true
self_term: paper                # SPEC D11: paper (literal equations)|skip|root
act: elu                        # sigma after the graph layer (the paper leaves it open)
negative_slope: 0.2             # LeakyReLU of the attention (GAT's value)
attn_dropout: 0.0               # dropout of the attention coefficients
