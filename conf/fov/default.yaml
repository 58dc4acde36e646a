# FOV sweep (SPEC 7).
radii: [1.0, 1.5, 2.0, 2.5, 3.0]
datasets: [ds1, ds4]
models: [cnn, sage, gat, giwt]
