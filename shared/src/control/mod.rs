//! Control in a learned model: [`policy`] (a deterministic control policy in the format of
//! `data/policies/`, the SB3 SAC and PPO actors) and [`simulate`] (the policy driving a
//! model or ensemble closed-loop from a start state, scored by the system's reward and
//! ended by its health rule on the predicted state: the model as a simulator).

pub mod policy;
pub mod simulate;
