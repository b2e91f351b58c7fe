//! Each node's health on `/diagnostics` (`diagnostic_msgs/msg/DiagnosticArray`), as
//! `diagnostic_updater` publishes it: once a second, one status per node with a level,
//! a message saying what is wrong (or that all is well) and its key figures. The figures
//! are the ones of the node's status topic, from the same counters.

use std::time::{Duration, Instant};

use maddpg_msgs::builtin_interfaces::Time;
use maddpg_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use maddpg_msgs::std_msgs::Header;
use ros2_client::Publisher;

use crate::dds::{NodeError, RosNode, qos};

/// How often a node reports its health, as `diagnostic_updater` does by default.
pub const DIAGNOSTICS_PERIOD: Duration = Duration::from_secs(1);

/// How a node is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Doing its job.
    Ok,
    /// Doing its job, with something to look at.
    Warn,
    /// Not doing its job.
    Error,
}

impl Level {
    fn code(self) -> u8 {
        match self {
            Level::Ok => DiagnosticStatus::OK,
            Level::Warn => DiagnosticStatus::WARN,
            Level::Error => DiagnosticStatus::ERROR,
        }
    }
}

/// One node's health: the worst level found, every reason for it, and the figures.
#[derive(Clone, Debug, PartialEq)]
pub struct Health {
    level: Level,
    problems: Vec<String>,
    values: Vec<KeyValue>,
}

impl Default for Health {
    fn default() -> Self {
        Self::new()
    }
}

impl Health {
    /// All well so far, no figures.
    pub fn new() -> Self {
        Self {
            level: Level::Ok,
            problems: Vec::new(),
            values: Vec::new(),
        }
    }

    /// Adds a figure.
    pub fn value(&mut self, key: &str, value: impl ToString) -> &mut Self {
        self.values.push(KeyValue {
            key: key.to_string(),
            value: value.to_string(),
        });
        self
    }

    /// Something to look at: the level is at least WARN.
    pub fn warn(&mut self, why: impl Into<String>) -> &mut Self {
        self.problem(Level::Warn, why.into())
    }

    /// The node cannot do its job: the level is ERROR.
    pub fn error(&mut self, why: impl Into<String>) -> &mut Self {
        self.problem(Level::Error, why.into())
    }

    fn problem(&mut self, level: Level, why: String) -> &mut Self {
        self.level = self.level.max(level);
        self.problems.push(why);
        self
    }

    /// The level reached.
    pub fn level(&self) -> Level {
        self.level
    }

    /// The status of node `fqn`, with `ok` as the message when nothing is wrong.
    pub fn status(&self, fqn: &str, ok: &str) -> DiagnosticStatus {
        DiagnosticStatus {
            level: self.level.code(),
            // diagnostic_updater names a status "<node>: <task>"; the node is the task here.
            name: format!("{}: health", fqn.trim_start_matches('/')),
            message: if self.problems.is_empty() {
                ok.to_string()
            } else {
                self.problems.join("; ")
            },
            hardware_id: fqn.to_string(),
            values: self.values.clone(),
        }
    }
}

/// A rate over the last report period: how much a count grew per second since the last
/// report, and whether it grew at all (what turns a count into a warning).
#[derive(Clone, Debug, Default)]
pub struct Since {
    last: Option<(u64, Instant)>,
}

impl Since {
    /// The growth of `count` since the last call, and per second over that time.
    pub fn grew(&mut self, count: u64, now: Instant) -> (u64, f64) {
        let (before, at) = self.last.unwrap_or((count, now));
        self.last = Some((count, now));
        let grown = count.saturating_sub(before);
        let secs = now.saturating_duration_since(at).as_secs_f64();
        (grown, if secs > 0.0 { grown as f64 / secs } else { 0.0 })
    }
}

/// A node's `/diagnostics` writer, publishing every [`DIAGNOSTICS_PERIOD`].
pub struct Diagnostics {
    publisher: Publisher<DiagnosticArray>,
    last: Option<Instant>,
    fqn: String,
}

impl Diagnostics {
    /// The writer of `node`'s health on `/diagnostics` (reliable, the last 10, as rclcpp's
    /// `diagnostic_updater`).
    pub fn new(node: &RosNode) -> Result<Self, NodeError> {
        Ok(Self {
            publisher: node.publisher("/diagnostics", qos::reliable(10))?,
            last: None,
            fqn: node.fqn(),
        })
    }

    /// Whether a report is due.
    pub fn due(&self) -> bool {
        self.last
            .is_none_or(|at| at.elapsed() >= DIAGNOSTICS_PERIOD)
    }

    /// Publishes `health` stamped `stamp` now (a lost report is replaced by the next).
    pub fn send(&mut self, stamp: Time, health: &Health, ok: &str) {
        self.last = Some(Instant::now());
        let array = DiagnosticArray {
            header: Header {
                stamp,
                frame_id: String::new(),
            },
            status: vec![health.status(&self.fqn, ok)],
        };
        let _ = self.publisher.publish(array);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_worst_problem_sets_the_level_and_every_one_is_said() {
        let mut h = Health::new();
        h.value("steps", 12);
        assert_eq!(h.status("/simulator", "stepping").message, "stepping");
        assert_eq!(h.status("/simulator", "x").level, DiagnosticStatus::OK);
        h.warn("uav silent");
        assert_eq!(h.level(), Level::Warn);
        h.error("no trainer heard");
        h.warn("2 commands refused");
        let s = h.status("/s2/simulator", "stepping");
        assert_eq!(s.level, DiagnosticStatus::ERROR);
        assert_eq!(
            s.message,
            "uav silent; no trainer heard; 2 commands refused"
        );
        assert_eq!(s.name, "s2/simulator: health");
        assert_eq!(s.hardware_id, "/s2/simulator");
        assert_eq!(s.values[0].key, "steps");
        assert_eq!(s.values[0].value, "12");
    }

    #[test]
    fn growth_is_counted_from_the_last_report() {
        let mut s = Since::default();
        let t0 = Instant::now();
        assert_eq!(s.grew(5, t0), (0, 0.0));
        let (grown, rate) = s.grew(25, t0 + Duration::from_secs(2));
        assert_eq!(grown, 20);
        assert!((rate - 10.0).abs() < 1e-9);
        assert_eq!(s.grew(25, t0 + Duration::from_secs(3)).0, 0);
    }
}
