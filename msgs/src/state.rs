//! The states the trainer and the simulator report in their status messages' `state`
//! field: one spelling for the node that sends it and every reader, Rust or not.

use std::fmt;

/// What a trainer (`TrainingStatus.state`) or simulator (`SimulatorStatus.state`) says
/// it is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NodeState {
    /// Trainer: no transition has come yet.
    Waiting,
    /// Trainer: filling the replay buffer before its first update round.
    WarmingUp,
    /// Trainer: learning.
    Training,
    /// Simulator: stepping the game.
    Running,
    /// Simulator: held by its `paused` parameter.
    Paused,
    /// Its work is done: every episode learned from (trainer) or played (simulator).
    Finished,
    /// Stopped before its work was done (Ctrl-C, a signal).
    Stopped,
}

impl NodeState {
    /// Every state, in the order above.
    pub const ALL: [NodeState; 7] = [
        NodeState::Waiting,
        NodeState::WarmingUp,
        NodeState::Training,
        NodeState::Running,
        NodeState::Paused,
        NodeState::Finished,
        NodeState::Stopped,
    ];

    /// The spelling on the wire: `waiting`, `warming_up`, `training`, `running`,
    /// `paused`, `finished`, `stopped`.
    pub const fn as_str(self) -> &'static str {
        match self {
            NodeState::Waiting => "waiting",
            NodeState::WarmingUp => "warming_up",
            NodeState::Training => "training",
            NodeState::Running => "running",
            NodeState::Paused => "paused",
            NodeState::Finished => "finished",
            NodeState::Stopped => "stopped",
        }
    }

    /// The state a status message's `state` names, if it is one of ours.
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }

    /// Finished or stopped: the node will report nothing more.
    pub fn is_over(self) -> bool {
        matches!(self, NodeState::Finished | NodeState::Stopped)
    }

    /// `Finished` if the work is done, else `Stopped`: the state of a last report.
    pub fn last(finished: bool) -> Self {
        if finished {
            NodeState::Finished
        } else {
            NodeState::Stopped
        }
    }
}

impl fmt::Display for NodeState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_reads_back_from_its_spelling() {
        for s in NodeState::ALL {
            assert_eq!(NodeState::parse(s.as_str()), Some(s));
            assert_eq!(s.to_string(), s.as_str());
        }
        assert_eq!(NodeState::parse("Finished"), None);
        assert!(NodeState::last(true).is_over() && NodeState::last(false).is_over());
        assert_eq!(NodeState::last(false), NodeState::Stopped);
        // The .msg files document every spelling for readers in other languages.
        let docs = [
            include_str!("../msg/TrainingStatus.msg"),
            include_str!("../msg/SimulatorStatus.msg"),
        ]
        .concat();
        for s in NodeState::ALL {
            assert!(docs.contains(&format!("\"{s}\"")), "{s} undocumented");
        }
    }
}
