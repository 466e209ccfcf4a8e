//! The learners: Soft Actor-Critic with quantile critics, the supervised baseline, the
//! replay buffer, and the training loop with checkpoints.
