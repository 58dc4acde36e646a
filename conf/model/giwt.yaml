# GIWT (docs/design.md#models): mini-VGG encoder, the GIWT message-passing layer, the
# direction mapper.
# Every key is a constructor argument of its _target_ (giwt.models.build_model_from_cfg
# refuses any other), so each model file lists only what its network takes.
defaults:
  - shared/turnnet@_here_
  - _self_
_target_: giwt.models.nets.GIWTNet
name: giwt
r_fov: ${sensor.r_fov}
# beta: docs/design.md#information-gain-beta; self_term: docs/design.md#giwt-self-term
beta: paper                     # paper|taylor|geometric|none; learned
                                # (the paper's beta times a learnable scalar, init 1)
pos_embedding: true
self_term: paper                # paper (literal equations)|skip|root
act: elu                        # sigma after the graph layer (the paper leaves it open)
negative_slope: 0.2             # LeakyReLU of the attention (GAT's value)
attn_dropout: 0.0               # dropout of the attention coefficients
