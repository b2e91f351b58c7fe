//! Which transitions the trainer takes into its replay buffer. A stream (one simulator's
//! `stream_id`) sends its steps in order through one DDS writer, so a step that is not
//! after the stream's last one (a duplicate, a replayed bag, a late copy), or one from a
//! second writer while the stream's own is alive (a forgery, a bag played over a live
//! run), is refused: no step enters the buffer twice or lands in another episode.
//! A writer that has sent nothing for the hand-over time gives its stream up to the next
//! one (a restarted simulator), which starts the stream afresh. "Alive" is "heard from
//! lately", not DDS liveliness: a simulator paused, or sending a batch less often than
//! the hand-over time (real time at a low rate), can lose its stream to a second
//! publisher in the meantime.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Where a stream is: its writer, the (episode, step) of its last step taken, and when
/// that writer was last heard.
#[derive(Debug, Clone)]
struct Owner<W> {
    writer: W,
    last: (u64, u32),
    heard: Instant,
}

/// Why a transition was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admitted {
    /// The first step of a stream not seen before.
    NewStream,
    /// The step after the stream's last one, from its writer.
    Next,
    /// The first step from a new writer of a stream whose writer fell quiet: the stream
    /// starts afresh (its open episode's rewards are dropped).
    HandedOver,
}

/// Why a transition was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Not after the stream's last step taken.
    #[error("episode {episode} step {step} is not after the last taken, episode {} step {}", last.0, last.1)]
    NotAfterLast {
        /// The refused step's episode.
        episode: u64,
        /// The refused step.
        step: u32,
        /// The last (episode, step) taken.
        last: (u64, u32),
    },
    /// From a second writer while the stream's own writer is alive.
    #[error(
        "a second publisher sent it while the stream's own publisher was heard {quiet_secs:.1} s ago"
    )]
    OtherWriter {
        /// Seconds since the stream's own writer was last heard.
        quiet_secs: f64,
    },
}

/// The streams seen so far, each with its writer and last step.
#[derive(Debug, Clone)]
pub struct StreamGate<W> {
    streams: BTreeMap<String, Owner<W>>,
    handover_after: Duration,
}

impl<W: PartialEq + Clone> StreamGate<W> {
    /// A gate where a writer quiet for `handover_after` gives its stream up.
    pub fn new(handover_after: Duration) -> Self {
        Self {
            streams: BTreeMap::new(),
            handover_after,
        }
    }

    /// Whether to take step `(episode, step)` of `stream_id`, sent by `writer`, heard at `now`.
    pub fn admit(
        &mut self,
        stream_id: &str,
        writer: &W,
        episode: u64,
        step: u32,
        now: Instant,
    ) -> Result<Admitted, Refusal> {
        let at = (episode, step);
        let Some(owner) = self.streams.get_mut(stream_id) else {
            self.streams.insert(
                stream_id.to_string(),
                Owner {
                    writer: writer.clone(),
                    last: at,
                    heard: now,
                },
            );
            return Ok(Admitted::NewStream);
        };
        if owner.writer != *writer {
            let quiet = now.saturating_duration_since(owner.heard);
            if quiet < self.handover_after {
                return Err(Refusal::OtherWriter {
                    quiet_secs: quiet.as_secs_f64(),
                });
            }
            *owner = Owner {
                writer: writer.clone(),
                last: at,
                heard: now,
            };
            return Ok(Admitted::HandedOver);
        }
        owner.heard = now;
        if at <= owner.last {
            return Err(Refusal::NotAfterLast {
                episode,
                step,
                last: owner.last,
            });
        }
        owner.last = at;
        Ok(Admitted::Next)
    }

    /// Streams seen.
    pub fn len(&self) -> usize {
        self.streams.len()
    }

    /// Whether no stream has been seen.
    pub fn is_empty(&self) -> bool {
        self.streams.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const HANDOVER: Duration = Duration::from_secs(5);

    /// A simulator's steps: `episodes` episodes of `len` steps, steps counted from 1.
    fn genuine(episodes: u64, len: u32) -> Vec<(u64, u32)> {
        (0..episodes)
            .flat_map(|e| (1..=len).map(move |s| (e, s)))
            .collect()
    }

    #[test]
    fn a_streams_own_steps_in_order_are_all_taken() {
        let mut g = StreamGate::new(HANDOVER);
        let t = Instant::now();
        let steps = genuine(3, 4);
        assert_eq!(g.admit("/sim", &1, 0, 1, t), Ok(Admitted::NewStream));
        for &(e, s) in &steps[1..] {
            assert_eq!(g.admit("/sim", &1, e, s, t), Ok(Admitted::Next));
        }
        assert_eq!(g.len(), 1);
    }

    #[test]
    fn duplicates_and_older_steps_are_refused() {
        let mut g = StreamGate::new(HANDOVER);
        let t = Instant::now();
        g.admit("/sim", &1, 2, 5, t).unwrap();
        let again = g.admit("/sim", &1, 2, 5, t);
        assert_eq!(
            again,
            Err(Refusal::NotAfterLast {
                episode: 2,
                step: 5,
                last: (2, 5)
            })
        );
        assert!(g.admit("/sim", &1, 1, 9, t).is_err());
        assert_eq!(g.admit("/sim", &1, 2, 6, t), Ok(Admitted::Next));
    }

    #[test]
    fn a_second_writer_is_refused_while_the_first_is_alive_and_takes_over_when_it_is_quiet() {
        let mut g = StreamGate::new(HANDOVER);
        let t = Instant::now();
        g.admit("/sim", &1, 0, 1, t).unwrap();
        // A far-future step from a forger does not block the stream.
        let forged = g.admit("/sim", &2, u64::MAX, u32::MAX, t + Duration::from_secs(1));
        assert!(
            matches!(forged, Err(Refusal::OtherWriter { quiet_secs }) if (quiet_secs - 1.0).abs() < 1e-9)
        );
        assert_eq!(g.admit("/sim", &1, 0, 2, t), Ok(Admitted::Next));
        // The first writer dies; a restarted simulator starts the stream afresh.
        let later = t + HANDOVER + Duration::from_millis(1);
        assert_eq!(g.admit("/sim", &3, 0, 1, later), Ok(Admitted::HandedOver));
        assert_eq!(g.admit("/sim", &3, 0, 2, later), Ok(Admitted::Next));
        // Now the old writer is the stranger.
        assert!(matches!(
            g.admit("/sim", &1, 0, 3, later),
            Err(Refusal::OtherWriter { .. })
        ));
    }

    #[test]
    fn streams_are_independent() {
        let mut g = StreamGate::new(HANDOVER);
        let t = Instant::now();
        g.admit("/s1", &1, 4, 4, t).unwrap();
        assert_eq!(g.admit("/s2", &2, 0, 1, t), Ok(Admitted::NewStream));
        assert_eq!(g.admit("/s1", &1, 4, 5, t), Ok(Admitted::Next));
    }

    proptest! {
        /// The genuine stream interleaved with duplicates, replays of any earlier step and
        /// forgeries of any step from another writer: exactly the genuine steps are taken,
        /// in order.
        #[test]
        fn only_the_genuine_steps_are_taken_whatever_else_arrives(
            episodes in 1u64..6,
            len in 1u32..8,
            noise in proptest::collection::vec(
                (0u8..3, any::<prop::sample::Index>(), any::<prop::sample::Index>(), any::<u64>(), any::<u32>()),
                0..60,
            ),
        ) {
            let steps = genuine(episodes, len);
            // Where each noise message goes, and what it is.
            let mut arrivals: Vec<(u32, (u64, u32))> = steps.iter().map(|&s| (1, s)).collect();
            for (kind, at, which, e, s) in noise {
                // After the stream's first step: a stranger first would own the stream
                // (see the hand-over test).
                let i = 1 + at.index(arrivals.len());
                let m = match kind {
                    // A copy of a step the stream's writer already sent.
                    0 => {
                        let sent: Vec<_> = arrivals[..i].iter().filter(|a| a.0 == 1).collect();
                        (1, sent[which.index(sent.len())].1)
                    }
                    // A forgery of any step from another writer.
                    1 => (2, (e, s)),
                    // A replay of any genuine step from a recorder.
                    _ => (3, steps[which.index(steps.len())]),
                };
                arrivals.insert(i, m);
            }
            let mut g = StreamGate::new(HANDOVER);
            let t = Instant::now();
            let taken: Vec<(u64, u32)> = arrivals
                .iter()
                .filter(|(w, (e, s))| g.admit("/sim", w, *e, *s, t).is_ok())
                .map(|&(_, s)| s)
                .collect();
            prop_assert_eq!(taken, steps);
        }
    }
}
