"""Learning: the models (a registry), the actor and its residual prior, IPPO and MAPPO, the
training loop, checkpoint selection and checkpoints."""
