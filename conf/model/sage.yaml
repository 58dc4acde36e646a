# SAGE baseline (SPEC 5): same encoder and mapper as GIWT.
defaults:
  - giwt
  - _self_
name: sage
