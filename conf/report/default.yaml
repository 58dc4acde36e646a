# Tables and figures (SPEC 7).
formats: [pdf, png]
tsne_samples: 400
tsne_perplexity: 30
