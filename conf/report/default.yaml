# Tables and figures (SPEC 7).
formats: [pdf, png]
tsne_samples: 400
tsne_perplexity: 30
models: [cnn, sage, gat, giwt]   # rows of Table I, in order
