//! One shared ring buffer of transitions, as the original's `ReplayBuffer`
//! (overwrite the oldest slot once full, sample slots uniformly with replacement).
//!
//! A transition is one contiguous f32 row:
//! `[obs_0..obs_N-1 | act_0..act_N-1 | rew_0..rew_N-1 | next_obs_0..next_obs_N-1 | done]`,
//! so the MADDPG critic's input (all observations, then all actions) is a
//! single prefix copy. A layout may end with the next actions of agents that
//! play a fixed policy (`next_act_0..next_act_K-1`), which the learners'
//! critic targets take in place of a target actor's. Rows live in fixed-size
//! chunks allocated as the buffer fills: memory follows use, and nothing is
//! ever copied to grow.

use std::ops::Range;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::LearnError;
use crate::linalg::MatRef;

/// Transitions per chunk: large enough that chunk lookups are rare, small
/// enough that a short run does not reserve much.
const CHUNK_TRANSITIONS: usize = 8192;

/// Where each part of a transition sits in its row.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransitionLayout {
    obs_dims: Vec<usize>,
    obs_offsets: Vec<usize>,
    act_dim: usize,
    #[serde(default)]
    next_acts: usize,
}

/// A part of a transition, for `gather`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// Agent `j`'s observation.
    Obs(usize),
    /// Agent `j`'s action as the critic sees it.
    Act(usize),
    /// Agent `j`'s reward.
    Reward(usize),
    /// Agent `j`'s next observation.
    NextObs(usize),
    /// 1.0 if the episode ended (not at a time limit), else 0.0.
    Done,
    /// Every agent's observation, concatenated.
    AllObs,
    /// Every agent's action, concatenated.
    AllAct,
    /// Every agent's next observation, concatenated.
    AllNextObs,
    /// All observations then all actions: the MADDPG critic's input.
    CriticInput,
    /// The `k`-th stored next action (of the `k`-th agent playing a fixed policy).
    NextAct(usize),
}

impl TransitionLayout {
    /// Layout for agents with these observation sizes and `act_dim` action values each.
    pub fn new(obs_dims: &[usize], act_dim: usize) -> Result<Self, LearnError> {
        if obs_dims.is_empty() {
            return Err(LearnError::Config("at least one agent is needed".into()));
        }
        if let Some(i) = obs_dims.iter().position(|&d| d == 0) {
            return Err(LearnError::Config(format!(
                "agent {i} has an empty observation"
            )));
        }
        if act_dim == 0 {
            return Err(LearnError::Config("actions need at least one value".into()));
        }
        let mut obs_offsets = Vec::with_capacity(obs_dims.len());
        let mut off = 0;
        for &d in obs_dims {
            obs_offsets.push(off);
            off += d;
        }
        Ok(Self {
            obs_dims: obs_dims.to_vec(),
            obs_offsets,
            act_dim,
            next_acts: 0,
        })
    }

    /// This layout with `k` next-action blocks at the end of each row.
    pub fn with_next_actions(mut self, k: usize) -> Self {
        self.next_acts = k;
        self
    }

    /// Next actions stored per row.
    pub fn next_actions(&self) -> usize {
        self.next_acts
    }

    /// Number of agents.
    pub fn num_agents(&self) -> usize {
        self.obs_dims.len()
    }

    /// Observation size of each agent.
    pub fn obs_dims(&self) -> &[usize] {
        &self.obs_dims
    }

    /// Action values per agent.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Sum of all observation sizes.
    pub fn obs_total(&self) -> usize {
        self.obs_dims.iter().sum()
    }

    /// f32 values per transition.
    pub fn stride(&self) -> usize {
        2 * self.obs_total()
            + self.num_agents() * (self.act_dim + 1)
            + 1
            + self.next_acts * self.act_dim
    }

    /// Position of a field within a row.
    pub fn range(&self, field: Field) -> Result<Range<usize>, LearnError> {
        let n = self.num_agents();
        let agent = |j: usize| {
            if j < n {
                Ok(j)
            } else {
                Err(LearnError::Input(format!(
                    "agent {j} does not exist; there are {n} agents"
                )))
            }
        };
        let ot = self.obs_total();
        let acts = ot;
        let rews = acts + n * self.act_dim;
        let next = rews + n;
        let done = next + ot;
        Ok(match field {
            Field::Obs(j) => {
                let j = agent(j)?;
                self.obs_offsets[j]..self.obs_offsets[j] + self.obs_dims[j]
            }
            Field::Act(j) => {
                let j = agent(j)?;
                acts + j * self.act_dim..acts + (j + 1) * self.act_dim
            }
            Field::Reward(j) => {
                let j = agent(j)?;
                rews + j..rews + j + 1
            }
            Field::NextObs(j) => {
                let j = agent(j)?;
                next + self.obs_offsets[j]..next + self.obs_offsets[j] + self.obs_dims[j]
            }
            Field::Done => done..done + 1,
            Field::AllObs => 0..ot,
            Field::AllAct => acts..rews,
            Field::AllNextObs => next..done,
            Field::CriticInput => 0..rews,
            Field::NextAct(k) => {
                if k >= self.next_acts {
                    return Err(LearnError::Input(format!(
                        "next action {k} is not stored; rows hold {}",
                        self.next_acts
                    )));
                }
                let at = done + 1 + k * self.act_dim;
                at..at + self.act_dim
            }
        })
    }
}

/// The ring buffer.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    layout: TransitionLayout,
    stride: usize,
    capacity: usize,
    chunk_len: usize,
    chunks: Vec<Vec<f32>>,
    len: usize,
    next: usize,
}

impl ReplayBuffer {
    /// Empty buffer holding at most `capacity` transitions of `layout`.
    pub fn new(layout: TransitionLayout, capacity: usize) -> Result<Self, LearnError> {
        if capacity == 0 {
            return Err(LearnError::Config(
                "replay capacity must be at least 1".into(),
            ));
        }
        let stride = layout.stride();
        Ok(Self {
            layout,
            stride,
            capacity,
            chunk_len: capacity.min(CHUNK_TRANSITIONS),
            chunks: Vec::new(),
            len: 0,
            next: 0,
        })
    }

    /// The row layout.
    pub fn layout(&self) -> &TransitionLayout {
        &self.layout
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Most transitions it holds.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Slot the next transition goes to.
    pub fn next_slot(&self) -> usize {
        self.next
    }

    /// Bytes of one stored transition.
    pub fn bytes_per_transition(&self) -> usize {
        self.stride * std::mem::size_of::<f32>()
    }

    /// Bytes currently allocated for rows.
    pub fn bytes_allocated(&self) -> usize {
        self.chunks
            .iter()
            .map(|c| c.capacity() * std::mem::size_of::<f32>())
            .sum()
    }

    #[inline]
    fn row_unchecked(&self, slot: usize) -> &[f32] {
        let (c, r) = (slot / self.chunk_len, slot % self.chunk_len);
        &self.chunks[c][r * self.stride..(r + 1) * self.stride]
    }

    /// Raw row of a filled slot.
    pub fn row(&self, slot: usize) -> Result<&[f32], LearnError> {
        if slot >= self.len {
            return Err(LearnError::Input(format!(
                "slot {slot} is not filled; the buffer holds {} transitions",
                self.len
            )));
        }
        Ok(self.row_unchecked(slot))
    }

    /// One field of a filled slot.
    pub fn get(&self, slot: usize, field: Field) -> Result<&[f32], LearnError> {
        let r = self.layout.range(field)?;
        Ok(&self.row(slot)?[r])
    }

    /// Writes the next row in place; `fill` must write every value.
    pub fn push_with(&mut self, fill: impl FnOnce(&TransitionLayout, &mut [f32])) {
        let slot = self.next;
        let (c, r) = (slot / self.chunk_len, slot % self.chunk_len);
        if c == self.chunks.len() {
            let rows = self.chunk_len.min(self.capacity - c * self.chunk_len);
            self.chunks.push(vec![0.0; rows * self.stride]);
        }
        fill(
            &self.layout,
            &mut self.chunks[c][r * self.stride..(r + 1) * self.stride],
        );
        self.next = (slot + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Appends a transition (overwriting the oldest once full). `actions` are
    /// the critic's view of each agent's action; `done` must be the
    /// environment's terminal flag only, never a time limit.
    pub fn push(
        &mut self,
        obs: &[&[f32]],
        actions: &[&[f32]],
        rewards: &[f32],
        next_obs: &[&[f32]],
        done: bool,
    ) -> Result<(), LearnError> {
        if self.layout.next_acts > 0 {
            return Err(LearnError::Input(format!(
                "these rows also hold {} next actions, which push does not write; fill them through push_with",
                self.layout.next_acts
            )));
        }
        validate_transition(
            &self.layout,
            obs,
            actions.len(),
            &|j| actions[j],
            rewards,
            next_obs,
        )?;
        self.push_with(|layout, row| {
            write_row(layout, row, obs, |j| actions[j], rewards, next_obs, done)
        });
        Ok(())
    }

    /// `batch` slots uniform with replacement over the filled part, as `random.randint(0, len - 1)`.
    pub fn make_index(&self, batch: usize, rng: &mut impl Rng) -> Result<Vec<usize>, LearnError> {
        let mut idx = vec![0; batch];
        self.make_index_into(&mut idx, rng)?;
        Ok(idx)
    }

    /// Allocation-free `make_index` into a caller's buffer.
    pub fn make_index_into(&self, idx: &mut [usize], rng: &mut impl Rng) -> Result<(), LearnError> {
        if self.len == 0 {
            return Err(LearnError::Input(
                "cannot sample from an empty replay buffer".into(),
            ));
        }
        // u64 ranges consume the RNG the same way on every platform.
        let len = self.len as u64;
        for i in idx {
            *i = rng.random_range(0..len) as usize;
        }
        Ok(())
    }

    /// Copies `field` of each sampled slot into column `j` of `dst`, rows
    /// `row_offset..row_offset + field_len`, where column `j` starts at `j * col_stride`.
    pub fn gather(
        &self,
        idx: &[usize],
        field: Field,
        dst: &mut [f32],
        row_offset: usize,
        col_stride: usize,
    ) -> Result<(), LearnError> {
        let r = self.layout.range(field)?;
        if row_offset + r.len() > col_stride {
            return Err(LearnError::Shape(format!(
                "field {field:?} of {} values at row {row_offset} does not fit a column of stride {col_stride}",
                r.len()
            )));
        }
        if !idx.is_empty() && dst.len() < (idx.len() - 1) * col_stride + row_offset + r.len() {
            return Err(LearnError::Shape(format!(
                "{} samples with column stride {col_stride} need {} values, the destination has {}",
                idx.len(),
                (idx.len() - 1) * col_stride + row_offset + r.len(),
                dst.len()
            )));
        }
        if let Some(&bad) = idx.iter().find(|&&s| s >= self.len) {
            return Err(LearnError::Input(format!(
                "index {bad} is past the {} filled slots; build indices with make_index",
                self.len
            )));
        }
        self.gather_unchecked(idx, r, dst, row_offset, col_stride);
        Ok(())
    }

    pub fn gather_unchecked(
        &self,
        idx: &[usize],
        r: Range<usize>,
        dst: &mut [f32],
        row_offset: usize,
        col_stride: usize,
    ) {
        let w = r.len();
        for (j, &slot) in idx.iter().enumerate() {
            let row = self.row_unchecked(slot);
            let o = j * col_stride + row_offset;
            dst[o..o + w].copy_from_slice(&row[r.clone()]);
        }
    }

    /// Calls `f(j, row)` with the row of each slot `idx[j]` in order,
    /// prefetching rows a few slots ahead: the rows of a sample are spread
    /// over the whole buffer, so without this every row waits for memory.
    pub fn for_rows_unchecked(&self, idx: &[usize], mut f: impl FnMut(usize, &[f32])) {
        const AHEAD: usize = 6;
        for (j, &slot) in idx.iter().enumerate() {
            if let Some(&next) = idx.get(j + AHEAD) {
                prefetch(self.row_unchecked(next));
            }
            f(j, self.row_unchecked(slot));
        }
    }

    /// Fills a whole `SampleBatch` for these indices.
    pub fn gather_batch(&self, idx: &[usize], batch: &mut SampleBatch) -> Result<(), LearnError> {
        if batch.layout != self.layout {
            return Err(LearnError::Shape(
                "the sample batch was built for a different transition layout".into(),
            ));
        }
        if idx.len() > batch.capacity {
            return Err(LearnError::Shape(format!(
                "{} indices exceed the sample batch capacity {}",
                idx.len(),
                batch.capacity
            )));
        }
        let n = self.layout.num_agents();
        batch.len = idx.len();
        for j in 0..n {
            let d = self.layout.obs_dims[j];
            let a = self.layout.act_dim;
            self.gather(idx, Field::Obs(j), &mut batch.obs[j], 0, d)?;
            self.gather(idx, Field::Act(j), &mut batch.act[j], 0, a)?;
            self.gather(idx, Field::NextObs(j), &mut batch.next_obs[j], 0, d)?;
            self.gather(idx, Field::Reward(j), &mut batch.rewards[j], 0, 1)?;
        }
        self.gather(idx, Field::Done, &mut batch.done, 0, 1)
    }
}

pub fn validate_transition<'a>(
    layout: &TransitionLayout,
    obs: &[&[f32]],
    n_actions: usize,
    action: &impl Fn(usize) -> &'a [f32],
    rewards: &[f32],
    next_obs: &[&[f32]],
) -> Result<(), LearnError> {
    let n = layout.num_agents();
    for (what, got) in [
        ("observations", obs.len()),
        ("actions", n_actions),
        ("rewards", rewards.len()),
        ("next observations", next_obs.len()),
    ] {
        if got != n {
            return Err(LearnError::Input(format!(
                "got {got} {what} for {n} agents"
            )));
        }
    }
    let finite = |what: &str, j: usize, v: &[f32]| {
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            Err(LearnError::Input(format!(
                "{what} of agent {j} has the non-finite value {} at index {k}; the environment must produce finite values",
                v[k]
            )))
        } else {
            Ok(())
        }
    };
    for j in 0..n {
        let d = layout.obs_dims[j];
        for (what, v) in [("observation", obs[j]), ("next observation", next_obs[j])] {
            if v.len() != d {
                return Err(LearnError::Shape(format!(
                    "{what} of agent {j} has {} values, expected {d}",
                    v.len()
                )));
            }
            finite(what, j, v)?;
        }
        let a = action(j);
        if a.len() != layout.act_dim {
            return Err(LearnError::Shape(format!(
                "action of agent {j} has {} values, the critic takes {}",
                a.len(),
                layout.act_dim
            )));
        }
        finite("action", j, a)?;
        finite("reward", j, &rewards[j..j + 1])?;
    }
    Ok(())
}

pub fn write_row<'a>(
    layout: &TransitionLayout,
    row: &mut [f32],
    obs: &[&[f32]],
    action: impl Fn(usize) -> &'a [f32],
    rewards: &[f32],
    next_obs: &[&[f32]],
    done: bool,
) {
    let n = layout.num_agents();
    let ot = layout.obs_total();
    let a = layout.act_dim;
    for j in 0..n {
        let (o, d) = (layout.obs_offsets[j], layout.obs_dims[j]);
        row[o..o + d].copy_from_slice(obs[j]);
        row[ot + j * a..ot + (j + 1) * a].copy_from_slice(action(j));
        row[ot + n * a + j] = rewards[j];
        let nx = ot + n * (a + 1) + o;
        row[nx..nx + d].copy_from_slice(next_obs[j]);
    }
    row[2 * ot + n * (a + 1)] = if done { 1.0 } else { 0.0 };
}

/// Preallocated per-agent batch matrices (one sample per column), filled by `gather_batch`.
#[derive(Clone, Debug)]
pub struct SampleBatch {
    layout: TransitionLayout,
    capacity: usize,
    len: usize,
    obs: Vec<Vec<f32>>,
    act: Vec<Vec<f32>>,
    rewards: Vec<Vec<f32>>,
    next_obs: Vec<Vec<f32>>,
    done: Vec<f32>,
}

impl SampleBatch {
    /// Buffers for up to `capacity` samples of `layout`.
    pub fn new(layout: &TransitionLayout, capacity: usize) -> Self {
        let per = |d: usize| -> Vec<Vec<f32>> {
            layout
                .obs_dims
                .iter()
                .map(|&od| vec![0.0; if d == 0 { od } else { d } * capacity])
                .collect()
        };
        Self {
            layout: layout.clone(),
            capacity,
            len: 0,
            obs: per(0),
            act: per(layout.act_dim),
            rewards: per(1),
            next_obs: per(0),
            done: vec![0.0; capacity],
        }
    }

    /// Samples in the last gather.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the last gather was empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Agent `j`'s observations (obs_dim x len).
    pub fn obs(&self, j: usize) -> MatRef<'_> {
        let d = self.layout.obs_dims[j];
        MatRef::from_parts(&self.obs[j][..d * self.len], d, self.len, d)
    }

    /// Agent `j`'s actions (act_dim x len).
    pub fn act(&self, j: usize) -> MatRef<'_> {
        let a = self.layout.act_dim;
        MatRef::from_parts(&self.act[j][..a * self.len], a, self.len, a)
    }

    /// Agent `j`'s next observations (obs_dim x len).
    pub fn next_obs(&self, j: usize) -> MatRef<'_> {
        let d = self.layout.obs_dims[j];
        MatRef::from_parts(&self.next_obs[j][..d * self.len], d, self.len, d)
    }

    /// Agent `j`'s rewards.
    pub fn rewards(&self, j: usize) -> &[f32] {
        &self.rewards[j][..self.len]
    }

    /// Done flags (0.0 / 1.0).
    pub fn done(&self) -> &[f32] {
        &self.done[..self.len]
    }
}

/// Asks the CPU to bring every cache line of `s` towards L1; no effect on values.
#[inline]
fn prefetch(s: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        const LINE: usize = 64 / std::mem::size_of::<f32>();
        let last = s.len().saturating_sub(1);
        for k in (0..s.len()).step_by(LINE).chain(std::iter::once(last)) {
            // SAFETY: a prefetch needs only SSE, which every x86-64 CPU has;
            // it reads no value and cannot fault, and `s[k..]` is in bounds.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(s[k..].as_ptr().cast()) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = s;
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn push_k(buf: &mut ReplayBuffer, k: usize) {
        let v = k as f32;
        let o0 = [v, v + 0.5];
        let o1 = [-v];
        let n0 = [v + 100.0, v + 100.5];
        let n1 = [-v - 100.0];
        buf.push(
            &[&o0, &o1],
            &[&[v * 10.0], &[v * 20.0]],
            &[v, -v],
            &[&n0, &n1],
            k.is_multiple_of(2),
        )
        .unwrap();
    }

    #[test]
    fn wrap_around_overwrites_oldest_in_slot_order() {
        let layout = TransitionLayout::new(&[2, 1], 1).unwrap();
        let mut buf = ReplayBuffer::new(layout, 5).unwrap();
        assert_eq!(buf.bytes_per_transition(), (2 * 3 + 2 * 2 + 1) * 4);
        for k in 0..12 {
            push_k(&mut buf, k);
            assert_eq!(buf.len(), (k + 1).min(5));
        }
        assert_eq!(buf.len(), 5);
        assert_eq!(buf.next_slot(), 2);
        // Slot s holds the latest k with k % 5 == s.
        let expect = [10, 11, 7, 8, 9];
        for (slot, &k) in expect.iter().enumerate() {
            let v = k as f32;
            let row = buf.row(slot).unwrap();
            assert_eq!(
                row,
                &[
                    v,
                    v + 0.5,
                    -v,
                    v * 10.0,
                    v * 20.0,
                    v,
                    -v,
                    v + 100.0,
                    v + 100.5,
                    -v - 100.0,
                    if k % 2 == 0 { 1.0 } else { 0.0 }
                ]
            );
            assert_eq!(buf.get(slot, Field::NextObs(1)).unwrap(), &[-v - 100.0]);
            assert_eq!(
                buf.get(slot, Field::CriticInput).unwrap(),
                &[v, v + 0.5, -v, v * 10.0, v * 20.0]
            );
        }
        assert!(buf.row(5).is_err());
        // Memory follows capacity, not a fixed chunk.
        assert_eq!(buf.bytes_allocated(), 5 * buf.bytes_per_transition());
    }

    #[test]
    fn memory_grows_with_use() {
        let layout = TransitionLayout::new(&[2, 1], 1).unwrap();
        let mut buf = ReplayBuffer::new(layout, 1_000_000).unwrap();
        assert_eq!(buf.bytes_allocated(), 0);
        push_k(&mut buf, 0);
        assert_eq!(
            buf.bytes_allocated(),
            CHUNK_TRANSITIONS * buf.bytes_per_transition()
        );
        for k in 1..=CHUNK_TRANSITIONS {
            push_k(&mut buf, k);
        }
        assert_eq!(
            buf.bytes_allocated(),
            2 * CHUNK_TRANSITIONS * buf.bytes_per_transition()
        );
        assert_eq!(
            buf.get(CHUNK_TRANSITIONS, Field::Reward(0)).unwrap(),
            &[CHUNK_TRANSITIONS as f32]
        );
    }

    #[test]
    fn make_index_covers_filled_part_uniformly() {
        let layout = TransitionLayout::new(&[2, 1], 1).unwrap();
        let mut buf = ReplayBuffer::new(layout, 10).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(buf.make_index(3, &mut rng).is_err());
        for k in 0..4 {
            push_k(&mut buf, k);
        }
        let idx = buf.make_index(40_000, &mut rng).unwrap();
        let mut counts = [0usize; 4];
        for &i in &idx {
            counts[i] += 1;
        }
        assert!(
            counts.iter().all(|&c| (c as f64 - 10_000.0).abs() < 400.0),
            "{counts:?}"
        );
        let again = buf
            .make_index(5, &mut ChaCha8Rng::seed_from_u64(9))
            .unwrap();
        assert_eq!(
            again,
            buf.make_index(5, &mut ChaCha8Rng::seed_from_u64(9))
                .unwrap()
        );
    }

    #[test]
    fn gather_fills_columns() {
        let layout = TransitionLayout::new(&[2, 1], 1).unwrap();
        let mut buf = ReplayBuffer::new(layout.clone(), 10).unwrap();
        for k in 0..4 {
            push_k(&mut buf, k);
        }
        let idx = [3, 1, 3];
        let mut batch = SampleBatch::new(&layout, 4);
        buf.gather_batch(&idx, &mut batch).unwrap();
        assert_eq!(batch.obs(0).col(1), &[1.0, 1.5]);
        assert_eq!(batch.next_obs(1).col(0), &[-103.0]);
        assert_eq!(batch.act(1).col(2), &[60.0]);
        assert_eq!(batch.rewards(1), &[-3.0, -1.0, -3.0]);
        assert_eq!(batch.done(), &[0.0, 0.0, 0.0]);
        // Into a padded destination at a row offset.
        let mut dst = vec![0.0; 3 * 4];
        buf.gather(&idx, Field::Obs(0), &mut dst, 1, 4).unwrap();
        assert_eq!(
            dst,
            [0.0, 3.0, 3.5, 0.0, 0.0, 1.0, 1.5, 0.0, 0.0, 3.0, 3.5, 0.0]
        );
        assert!(buf.gather(&idx, Field::Obs(0), &mut dst, 3, 4).is_err());
        assert!(buf.gather(&[7], Field::Obs(0), &mut dst, 0, 4).is_err());
        assert!(buf.gather(&idx, Field::Obs(2), &mut dst, 0, 4).is_err());
    }

    #[test]
    fn push_rejects_bad_input() {
        let layout = TransitionLayout::new(&[2, 1], 1).unwrap();
        let mut buf = ReplayBuffer::new(layout, 10).unwrap();
        let e = buf.push(
            &[&[0.0, 0.0], &[0.0]],
            &[&[0.0], &[0.0]],
            &[0.0, f32::NAN],
            &[&[0.0, 0.0], &[0.0]],
            false,
        );
        assert!(e.unwrap_err().to_string().contains("reward of agent 1"));
        let e = buf.push(
            &[&[0.0], &[0.0]],
            &[&[0.0], &[0.0]],
            &[0.0, 0.0],
            &[&[0.0, 0.0], &[0.0]],
            false,
        );
        assert!(e.unwrap_err().to_string().contains("expected 2"));
        assert!(buf.is_empty());
    }

    #[test]
    fn next_actions_end_the_row() {
        let plain = TransitionLayout::new(&[2, 1], 2).unwrap();
        let layout = plain.clone().with_next_actions(2);
        assert_eq!(layout.next_actions(), 2);
        assert_eq!(layout.stride(), plain.stride() + 2 * 2);
        let done = layout.range(Field::Done).unwrap().start;
        assert_eq!(done, plain.range(Field::Done).unwrap().start);
        assert_eq!(layout.range(Field::NextAct(0)).unwrap(), done + 1..done + 3);
        assert_eq!(layout.range(Field::NextAct(1)).unwrap(), done + 3..done + 5);
        assert_eq!(
            layout.range(Field::NextAct(1)).unwrap().end,
            layout.stride()
        );
        let e = layout.range(Field::NextAct(2)).unwrap_err().to_string();
        assert!(e.contains("next action 2 is not stored"), "{e}");
        assert!(plain.range(Field::NextAct(0)).is_err());
        let mut buf = ReplayBuffer::new(layout, 4).unwrap();
        let e = buf
            .push(
                &[&[0.0; 2], &[0.0]],
                &[&[0.0; 2], &[0.0; 2]],
                &[0.0, 0.0],
                &[&[0.0; 2], &[0.0]],
                false,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("push_with"), "{e}");
        assert!(buf.is_empty());
    }
}
