"""The ConvLSTM policy: network, normalisation, training, checkpoints, evaluation."""
