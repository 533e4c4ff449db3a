"""Running a training: the config and presets, the trainer, episodes (rollout), worker processes and
Ray actors, checkpoints and the run log."""
