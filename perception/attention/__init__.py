"""The spatiotemporal attention model of paper 3.1-3.2: dataset, network, training, inference."""
