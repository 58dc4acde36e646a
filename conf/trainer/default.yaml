# Training (docs/design.md#models): cross-entropy, Adam, early stopping on validation accuracy.
max_epochs: 12
patience: 4                # epochs without val-acc improvement before stopping
lr: 1.0e-3
weight_decay: 0.0
device: auto               # auto|cpu|cuda (auto: CUDA when present); cuda without a GPU is an error
precision: bf16            # fp32|bf16 autocast of training steps; bf16 falls back to fp32 (warning)
                           # where the CPU/GPU lacks it; evaluation always runs fp32
channels_last: true        # encoder convolutions in the channels-last layout (faster in oneDNN/cuDNN)
lookup_stem: true          # the encoder's first conv, batch norm and pooling by table lookup on binary
                           # CPU maps (same values and gradients; false: the layers themselves)
cuda_batch_size: null      # graphs per batch on a GPU; null = data.batch_size
threads: 1                 # torch intra-op threads on CPU, in training and in the rollouts' model
batching: nodes            # nodes: training batches of a fixed node count (batch_size x mean nodes
                           # per graph), so activation buffers keep one size and the CPU heap stays
                           # bounded; graphs: batch_size graphs a batch (node count varies)
seeds: [0]                 # seeds trained per (dataset, model) by the workflow
group: null                # MLflow tag grouping runs of one sweep (set by the workflow)
experiment: train          # MLflow experiment (logger.experiments key): train, fov for sweep points,
                           # split for the runs on datasets split by sample
