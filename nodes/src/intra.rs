//! Intra-process delivery between the nodes of one process (`maddpg launch --composed`),
//! like rclcpp's intra-process communication between the nodes of a component container:
//! a [`Writer`](crate::dds::Writer)'s sample (observations, commands, odometry, markers,
//! animals, `/tf`; never a plain publisher's: transitions, weights, statuses, `/clock`) is
//! handed straight to the same-process subscriptions of its topic and type, and goes out
//! over DDS too whenever a reader of the topic outside this process's participants has been
//! discovered. Every subscription keeps its DDS reader, so the graph shows it and
//! publishers in other processes reach it; that reader drops every DDS sample from a
//! writer of this process, which hands its samples over in process.
//!
//! Only for volatile, keep-last topics: a late joiner of a transient-local topic needs the
//! writer's history, which only DDS keeps.
//!
//! Off unless [`enable`] was called: a node alone in its process, or several started by a
//! test, talk over DDS only, as before.

use std::any::{Any, TypeId};
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, LazyLock, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

use ros2_client::{Gid, MessageInfo};
use rustdds::GUID;
use rustdds::discovery::DiscoveredReaderData;

static ENABLED: AtomicBool = AtomicBool::new(false);

/// A topic's full name and the message type its samples are.
type TopicKey = (String, TypeId);

/// The process's subscriptions by topic and message type, and its writers' identities.
struct Bus {
    /// Each an `Inbox<M>` of the key's type, erased.
    inboxes: Mutex<HashMap<TopicKey, Vec<Weak<dyn Any + Send + Sync>>>>,
    /// Bumped when a subscription is added, so that a writer looks its readers up again.
    generation: AtomicU64,
    /// Every identity a writer of this process has had. Never removed: a retired
    /// publisher's DDS samples may still be on their way, and GUIDs are not reused.
    writers: Mutex<HashSet<Gid>>,
    /// This process's participants: a reader of any other is elsewhere.
    participants: Mutex<HashSet<[u8; 12]>>,
}

static BUS: LazyLock<Bus> = LazyLock::new(|| Bus {
    inboxes: Mutex::new(HashMap::new()),
    generation: AtomicU64::new(0),
    writers: Mutex::new(HashSet::new()),
    participants: Mutex::new(HashSet::new()),
});

/// How often a writer whose matches did not change looks again for readers elsewhere:
/// ros2-client counts a match some time after RustDDS made it, so a reader that joins
/// mid-run may miss up to this much of the topic. A look costs tens of microseconds.
const LOOK_AGAIN: Duration = Duration::from_millis(50);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Every critical section here is a push, a pop or an insert: never half done.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Turns intra-process delivery on for this process, for every writer and subscription
/// made from now on. Called once, before the composed nodes open.
pub fn enable() {
    ENABLED.store(true, Ordering::Release);
}

/// Whether [`enable`] was called.
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Acquire)
}

/// Whether `gid` is (or was) a writer of this process that hands its samples over in
/// process.
pub fn is_local_writer(gid: &Gid) -> bool {
    lock(&BUS.writers).contains(gid)
}

/// The participant part of an entity's GUID (its first 12 bytes).
fn participant_of(guid: GUID) -> [u8; 12] {
    let bytes = guid.to_bytes();
    let mut prefix = [0; 12];
    prefix.copy_from_slice(&bytes[..12]);
    prefix
}

/// Counts the participant `guid` as one of this process's (each composed node's).
pub fn add_participant(guid: GUID) {
    if enabled() {
        lock(&BUS.participants).insert(participant_of(guid));
    }
}

/// Whether `readers` (discovered by a participant) hold a reader of the DDS topic `topic`
/// in a participant of another process.
fn reader_elsewhere(readers: &[DiscoveredReaderData], topic: &str) -> bool {
    let ours = lock(&BUS.participants);
    readers.iter().any(|r| {
        r.subscription_topic_data.topic_name() == topic
            && !ours.contains(&participant_of(r.reader_proxy.remote_reader_guid))
    })
}

/// The samples same-process writers handed to one subscription, oldest first, kept to the
/// subscription's history depth (a full inbox drops its oldest, as KeepLast does).
pub struct Inbox<M> {
    queue: Mutex<VecDeque<(M, MessageInfo)>>,
    depth: usize,
    /// Wakes the [`Waiter`](crate::dds::Waiter) the subscription is registered with.
    waker: Mutex<Option<Arc<mio::Waker>>>,
}

impl<M: Send + 'static> Inbox<M> {
    /// The inbox of a new subscription to `topic` keeping `depth` samples, registered with
    /// the process's writers; `None` when intra-process delivery is off.
    pub fn subscribe(topic: &str, depth: usize) -> Option<Arc<Self>> {
        enabled().then(|| Self::register(topic, depth))
    }

    fn register(topic: &str, depth: usize) -> Arc<Self> {
        let inbox = Arc::new(Self {
            queue: Mutex::new(VecDeque::new()),
            depth: depth.max(1),
            waker: Mutex::new(None),
        });
        let erased: Arc<dyn Any + Send + Sync> = inbox.clone();
        let mut inboxes = lock(&BUS.inboxes);
        let list = inboxes
            .entry((topic.to_string(), TypeId::of::<M>()))
            .or_default();
        list.retain(|w| w.strong_count() > 0);
        list.push(Arc::downgrade(&erased));
        BUS.generation.fetch_add(1, Ordering::AcqRel);
        inbox
    }

    /// Wakes `waker` whenever a sample arrives from now on.
    pub fn wake_with(&self, waker: Arc<mio::Waker>) {
        *lock(&self.waker) = Some(waker);
    }

    /// The oldest sample waiting, if any.
    pub fn pop(&self) -> Option<(M, MessageInfo)> {
        lock(&self.queue).pop_front()
    }

    fn push(&self, sample: (M, MessageInfo)) {
        {
            let mut q = lock(&self.queue);
            if q.len() == self.depth {
                q.pop_front();
            }
            q.push_back(sample);
        }
        if let Some(w) = lock(&self.waker).as_ref() {
            // A wake-up that cannot be sent leaves the sample for the waiter's next look
            // (every node waits with a time-out).
            let _ = w.wake();
        }
    }
}

/// A writer's side: the inboxes of its topic and type, looked up again when subscriptions
/// are added.
pub struct Outbox<M> {
    topic: String,
    /// The topic's DDS name (`rt/...`), as discovery reports readers of it.
    dds_topic: String,
    gid: Gid,
    generation: u64,
    inboxes: Vec<Weak<Inbox<M>>>,
    sequence: i64,
    /// The last look for readers elsewhere: the matches then, when, and what it found.
    looked: Option<(usize, Instant, bool)>,
}

impl<M: Clone + Send + Sync + 'static> Outbox<M> {
    /// The outbox of a writer on `topic` whose DDS identity is `gid`; `None` when
    /// intra-process delivery is off.
    pub fn open(topic: &str, gid: Gid) -> Option<Self> {
        enabled().then(|| Self::register(topic, gid))
    }

    fn register(topic: &str, gid: Gid) -> Self {
        lock(&BUS.writers).insert(gid);
        Self {
            topic: topic.to_string(),
            dds_topic: format!("rt{topic}"),
            gid,
            // Not a generation the bus has had: the first delivery looks the readers up.
            generation: u64::MAX,
            inboxes: Vec::new(),
            sequence: 0,
            looked: None,
        }
    }

    /// The writer's DDS identity changed (its publisher was made again).
    pub fn set_gid(&mut self, gid: Gid) {
        lock(&BUS.writers).insert(gid);
        self.gid = gid;
        self.looked = None;
    }

    /// Whether the sample just handed over must go out over DDS too: when a reader of the
    /// topic in another process has been discovered (`discovered` lists them; called only
    /// when `matched`, the writer's DDS matches, changed or [`LOOK_AGAIN`] passed), and
    /// when no subscription of this process took it. Discovery comes before matching, so a
    /// reader elsewhere is never matched unseen.
    pub fn also_over_dds(
        &mut self,
        handed: usize,
        matched: usize,
        discovered: impl FnOnce() -> Vec<DiscoveredReaderData>,
    ) -> bool {
        if handed == 0 {
            return true;
        }
        let now = Instant::now();
        let elsewhere = match self.looked {
            Some((m, at, elsewhere)) if m == matched && now - at < LOOK_AGAIN => elsewhere,
            _ => {
                let elsewhere = reader_elsewhere(&discovered(), &self.dds_topic);
                self.looked = Some((matched, now, elsewhere));
                elsewhere
            }
        };
        elsewhere || matched > handed
    }

    /// Hands `message` to every same-process subscription of the topic and returns how
    /// many took it.
    pub fn deliver(&mut self, message: &M) -> usize {
        let now = BUS.generation.load(Ordering::Acquire);
        if now != self.generation {
            self.generation = now;
            let key = (self.topic.clone(), TypeId::of::<M>());
            self.inboxes = lock(&BUS.inboxes)
                .get(&key)
                .into_iter()
                .flatten()
                .filter_map(|w| w.upgrade()?.downcast::<Inbox<M>>().ok())
                .map(|i| Arc::downgrade(&i))
                .collect();
        }
        self.sequence += 1;
        let mut handed = 0;
        for inbox in self.inboxes.iter().filter_map(Weak::upgrade) {
            let info = MessageInfo::new(None, None, self.sequence, self.gid, None);
            inbox.push((message.clone(), info));
            handed += 1;
        }
        handed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gid(n: u8) -> Gid {
        Gid::from([n; 16])
    }

    #[test]
    fn a_sample_reaches_each_subscription_of_its_topic_and_type_only() {
        // The bus itself, without `enable`: the other tests of this process keep to DDS.
        let a = Inbox::<u32>::register("/intra_test/a", 2);
        let a2 = Inbox::<u32>::register("/intra_test/a", 2);
        let other_type = Inbox::<u64>::register("/intra_test/a", 2);
        let other_topic = Inbox::<u32>::register("/intra_test/b", 2);
        let mut out = Outbox::<u32>::register("/intra_test/a", gid(1));
        assert!(is_local_writer(&gid(1)));
        assert_eq!(out.deliver(&7), 2);
        assert_eq!(
            a.pop().map(|(m, i)| (m, i.publisher_gid())),
            Some((7, gid(1)))
        );
        assert_eq!(a2.pop().map(|(m, _)| m), Some(7));
        assert!(a.pop().is_none());
        assert!(other_type.pop().is_none());
        assert!(other_topic.pop().is_none());
        // A subscription made after the writer is found at the next delivery.
        let late = Inbox::<u32>::register("/intra_test/a", 2);
        assert_eq!(out.deliver(&8), 3);
        assert_eq!(late.pop().map(|(m, _)| m), Some(8));
        // A dropped subscription is not counted.
        drop(late);
        assert_eq!(out.deliver(&9), 2);
        // A retired identity stays ours: its DDS samples may still arrive.
        out.set_gid(gid(2));
        assert!(is_local_writer(&gid(1)) && is_local_writer(&gid(2)));
        assert!(!is_local_writer(&gid(9)));
    }

    #[test]
    fn a_sample_nobody_here_took_or_a_reader_elsewhere_goes_over_dds() {
        let mut out = Outbox::<u32>::register("/intra_test/dds", gid(4));
        let looks = std::cell::Cell::new(0);
        let look = || {
            looks.set(looks.get() + 1);
            Vec::new()
        };
        assert!(
            out.also_over_dds(0, 3, look),
            "no local subscription took it"
        );
        assert_eq!(looks.get(), 0);
        assert!(!out.also_over_dds(2, 2, look), "only ours are matched");
        assert!(!out.also_over_dds(2, 2, look));
        assert_eq!(looks.get(), 1, "matches unchanged: no new look");
        assert!(out.also_over_dds(2, 3, look), "more matches than ours");
        assert_eq!(looks.get(), 2, "matches changed: looked again");
    }

    /// A reader of `topic` in the participant whose GUID starts with `participant`.
    fn reader(participant: u8, topic: &str) -> DiscoveredReaderData {
        let mut bytes = [participant; 16];
        bytes[12..].copy_from_slice(&[0, 0, 1, 0x07]);
        let guid = GUID::from_bytes(bytes);
        DiscoveredReaderData {
            reader_proxy: rustdds::discovery::ReaderProxy::new(guid, false, vec![], vec![]),
            subscription_topic_data: rustdds::discovery::SubscriptionBuiltinTopicData::new(
                guid,
                None,
                topic.to_string(),
                "maddpg_msgs::msg::dds_::AgentObservation_".to_string(),
                &rustdds::QosPolicyBuilder::new().build(),
                None,
            ),
            content_filter: None,
            user_data: Vec::new(),
        }
    }

    #[test]
    fn a_reader_elsewhere_is_one_of_the_topic_in_a_participant_not_ours() {
        lock(&BUS.participants).insert([40; 12]);
        let topic = "rt/intra_test/poacher/observation";
        assert!(!reader_elsewhere(&[reader(40, topic)], topic), "ours");
        assert!(!reader_elsewhere(
            &[reader(41, "rt/intra_test/other")],
            topic
        ));
        assert!(reader_elsewhere(
            &[reader(40, topic), reader(41, topic)],
            topic
        ));
        let mut out = Outbox::<u32>::register("/intra_test/poacher/observation", gid(5));
        assert!(!out.also_over_dds(1, 1, || vec![reader(40, topic)]));
        // A change of the matches looks again at once.
        assert!(out.also_over_dds(1, 2, || vec![reader(40, topic), reader(41, topic)]));
    }

    #[test]
    fn a_full_inbox_keeps_the_newest_samples() {
        let a = Inbox::<u32>::register("/intra_test/depth", 2);
        let mut out = Outbox::<u32>::register("/intra_test/depth", gid(3));
        for m in 1..=3 {
            out.deliver(&m);
        }
        assert_eq!(a.pop().map(|(m, _)| m), Some(2));
        assert_eq!(a.pop().map(|(m, _)| m), Some(3));
        assert!(a.pop().is_none());
    }
}
