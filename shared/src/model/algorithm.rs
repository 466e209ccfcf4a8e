//! Which learner trained a model: the `algorithm` of its metadata.
//!
//! An enum rather than a string so that the readers that act on it (the critics band needs
//! a SAC run, the trainer names its learner) compare a value, not a spelling. Its names are
//! the strings the files have always held, both ways. A name of no learner of this project
//! (a model written by another tool, or by a later learner) is kept as
//! [`Other`](Algorithm::Other) and written back unchanged: the algorithm only describes a
//! model, nothing in reading or running one depends on it, and the viewer shows such a
//! model under its own name.

use serde::{Deserialize, Serialize};

/// The learner that trained a model.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(from = "String", into = "String")]
pub enum Algorithm {
    /// Soft Actor-Critic with quantile critics (the paper): `"sac"`.
    Sac,
    /// The paper's supervised baseline, one-step regression on true windows: `"sl"`.
    Sl,
    /// Supervised on K-step bootstrapped rollouts (not in the paper): `"rollout"`.
    Rollout,
    /// Freshly initialised weights (tests, benchmarks, fixtures): `"untrained"`.
    Untrained,
    /// Any other name, as the file has it.
    Other(String),
}

impl Algorithm {
    /// The learners of this project, in the order above.
    pub const KNOWN: [Algorithm; 4] = [Algorithm::Sac, Algorithm::Sl, Algorithm::Rollout, Algorithm::Untrained];

    /// The name in files and messages.
    pub fn as_str(&self) -> &str {
        match self {
            Algorithm::Sac => "sac",
            Algorithm::Sl => "sl",
            Algorithm::Rollout => "rollout",
            Algorithm::Untrained => "untrained",
            Algorithm::Other(name) => name,
        }
    }
}

impl From<&str> for Algorithm {
    /// The algorithm a file names `name`; a name of no learner here is [`Algorithm::Other`].
    fn from(name: &str) -> Algorithm {
        Algorithm::KNOWN
            .into_iter()
            .find(|a| a.as_str() == name)
            .unwrap_or_else(|| Algorithm::Other(name.to_string()))
    }
}

impl From<String> for Algorithm {
    fn from(name: String) -> Algorithm {
        Algorithm::from(name.as_str())
    }
}

impl From<Algorithm> for String {
    fn from(a: Algorithm) -> String {
        match a {
            Algorithm::Other(name) => name,
            known => known.as_str().to_string(),
        }
    }
}

impl std::fmt::Display for Algorithm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The name as text, for code that shows it (labels, messages, report rows), so that it
/// reads the name a file holds without a conversion at each place.
impl std::ops::Deref for Algorithm {
    type Target = str;

    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl PartialEq<str> for Algorithm {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for Algorithm {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    /// The names are the files' strings, both ways; another name is kept as it is.
    #[wasm_bindgen_test(unsupported = test)]
    fn names_round_trip() {
        for a in Algorithm::KNOWN {
            assert_eq!(Algorithm::from(a.as_str()), a);
            let json = serde_json::to_string(&a).unwrap();
            assert_eq!(json, format!("\"{a}\""));
            assert_eq!(serde_json::from_str::<Algorithm>(&json).unwrap(), a);
        }
        let ppo: Algorithm = serde_json::from_str("\"ppo\"").unwrap();
        assert_eq!(ppo, Algorithm::Other("ppo".into()));
        assert_eq!(serde_json::to_string(&ppo).unwrap(), "\"ppo\"");
        assert!(serde_json::from_str::<Algorithm>("3").is_err());
    }
}
