"""ICPRL model backends on transformers: the `hf` policy and world model, and Turn-Aware GRPO (`icprl train-policy`)."""
