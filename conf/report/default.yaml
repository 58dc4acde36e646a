# Tables and figures (SPEC 7).
formats: [pdf, png]
tsne_samples: 400
tsne_perplexity: 30
models: [cnn, sage, gat, giwt]   # rows of Table I, in order
trajectory_policies: [right, giwt]   # the two policies drawn in the trajectories figure
tsne_checkpoint_data: ds1            # Table I run whose GIWT checkpoint and test split feed t-SNE
bootstrap: 1000                      # Table II: bootstrap resamples of the 95 % intervals
table3_maps: 10                      # Table III: first Task II evaluation maps listed
table3_policies: [left, right, random, cnn, giwt]   # Table III columns, in order
model_input_data: ds4                 # test split of the model-input figure (Fig. 3b): Task II, wide graphs
