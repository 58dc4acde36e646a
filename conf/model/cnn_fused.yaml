# CNN on early-fused maps (docs/design.md#models): the neighbours' occupied and free cells
# drawn into node 0's goal frame on a canvas spanning [-r_com, r_com], then the CNN's
# encoder and mapper (giwt.models.fused). At r_com = r_fov the canvas is a local map's size.
defaults:
  - shared/turnnet@_here_
  - _self_
_target_: giwt.models.fused.FusedCNNNet
name: cnn_fused
r_fov: ${sensor.r_fov}                    # [m] half-width of each node's local map
r_com: ${comm.r_com}                      # [m] half-width of the fused canvas
map_resolution: ${sensor.map_resolution}  # [m] cell size of the maps and the canvas
