//! Learners to and from checkpoints: the config, every network, Adam state and RNG stream.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::LearnError;

use super::*;

/// Format version of serialized learners.
pub(super) const CHECKPOINT_VERSION: u32 = 1;

impl Maddpg {
    pub(super) fn from_state(st: StateOwned) -> Result<Self, LearnError> {
        let bad = |m: String| Err(LearnError::Checkpoint(m));
        if st.version != CHECKPOINT_VERSION {
            return bad(format!(
                "checkpoint format version {} is not the supported version {CHECKPOINT_VERSION}",
                st.version
            ));
        }
        st.config
            .validate()
            .map_err(|e| LearnError::Checkpoint(e.to_string()))?;
        if st.agents.len() != st.obs_dims.len() {
            return bad(format!(
                "{} agents but {} observation sizes",
                st.agents.len(),
                st.obs_dims.len()
            ));
        }
        let algorithms: Vec<Algorithm> = st.agents.iter().map(|a| a.algorithm).collect();
        // A fresh learner gives the expected shapes and the empty replay buffer.
        let mut fresh = Maddpg::new(&st.obs_dims, &algorithms, st.config.clone(), 0)
            .map_err(|e| LearnError::Checkpoint(e.to_string()))?;
        for (i, (got, want)) in st.agents.iter().zip(&fresh.agents).enumerate() {
            let nets = [
                ("actor", &got.actor.net, &want.actor.net),
                ("target actor", &got.target_actor, &want.target_actor),
                ("critic", &got.critic, &want.critic),
                ("target critic", &got.target_critic, &want.target_critic),
            ];
            for (name, g, w) in nets {
                if g.sizes() != w.sizes() {
                    return bad(format!(
                        "agent {i}'s {name} has sizes {:?}, the config and observation sizes need {:?}",
                        g.sizes(),
                        w.sizes()
                    ));
                }
            }
            if got.actor.head != st.config.actor_head
                || got.actor.critic_action != st.config.critic_action
            {
                return bad(format!(
                    "agent {i}'s policy head or critic action disagrees with the config"
                ));
            }
            for (name, opt, net) in [
                ("actor", &got.actor_opt, &got.actor.net),
                ("critic", &got.critic_opt, &got.critic),
            ] {
                if opt.len() != net.num_params() {
                    return bad(format!(
                        "agent {i}'s {name} optimiser has {} moments for {} parameters",
                        opt.len(),
                        net.num_params()
                    ));
                }
                if opt.m().iter().chain(opt.v()).any(|v| !v.is_finite())
                    || opt.v().iter().any(|&v| v < 0.0)
                {
                    return bad(format!(
                        "agent {i}'s {name} optimiser moments are not finite or negative"
                    ));
                }
            }
        }
        fresh.agents = st.agents;
        let adam = fresh.config.adam();
        for a in &mut fresh.agents {
            a.actor_opt.set_config(adam);
            a.critic_opt.set_config(adam);
        }
        Ok(fresh)
    }
}

#[derive(Serialize)]
pub(super) struct StateRef<'a> {
    pub(super) version: u32,
    pub(super) config: &'a Config,
    pub(super) obs_dims: &'a [usize],
    pub(super) agents: &'a [Agent],
}

#[derive(Deserialize)]
pub(super) struct StateOwned {
    pub(super) version: u32,
    pub(super) config: Config,
    pub(super) obs_dims: Vec<usize>,
    pub(super) agents: Vec<Agent>,
}

/// Checkpoints hold the config, every network, Adam state and RNG stream;
/// not the replay buffer, which refills (and warms up again) after loading.
impl Serialize for Maddpg {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        StateRef {
            version: CHECKPOINT_VERSION,
            config: &self.config,
            obs_dims: &self.obs_dims,
            agents: &self.agents,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Maddpg {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let st = StateOwned::deserialize(d)?;
        Maddpg::from_state(st).map_err(serde::de::Error::custom)
    }
}
