//! The simulator's worlds without DDS: each world's episode stream ([`GameStream`]) and
//! the worlds stepped together ([`Worlds`]): which of them play under an episode budget,
//! their stamps, transitions and finished episodes. The simulator node moves their
//! messages; unit tests drive them with chosen controls.

use maddpg_msgs::builtin_interfaces::Time;
use maddpg_msgs::{Episode, StepMeta, Transition, TransitionBatch};
use maddpg_world::{AgentId, Control, EndingCounts, Env, EpisodeOutcome};

/// The simulated time of one step, ns (the world's `dt` = 0.1 s).
const STEP_NANOS: i64 = 100_000_000;

/// The stamp of simulator step `step` (the /clock time).
pub fn stamp_of(step: u64) -> Time {
    Time::from_nanos(step as i64 * STEP_NANOS)
}

/// The progress line of episode `o`, with how the episodes so far ended: `episode 3:
/// poacher caught at step 12; returns [-1.00, 1.00, 1.00]; so far 2 caught, 0 captured,
/// 1 timed out`.
pub fn progress_line(o: &EpisodeOutcome, so_far: &EndingCounts) -> String {
    let returns: Vec<String> = o.returns.iter().map(|r| format!("{r:.2}")).collect();
    format!(
        "episode {}: {}; returns [{}]; so far {} caught, {} captured, {} timed out",
        o.episode + 1,
        o.ending,
        returns.join(", "),
        so_far.caught,
        so_far.captured,
        so_far.timed_out
    )
}

/// The simulator's game side, without DDS: the episode stream, each agent's observation
/// before and after a step, the transitions batched for the trainer, and how the
/// episodes ended. `run` moves its messages; unit tests drive it with chosen controls.
pub struct GameStream {
    env: Env,
    stream_id: String,
    obs64: Vec<f64>,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    batch: TransitionBatch,
    sim_step: u64,
    endings: EndingCounts,
    /// An episode ended with the last step; the next starts at the next `meta` or `step`
    /// (so the ended one's last state is still there to be shown).
    ended: bool,
}

/// What one step of a [`GameStream`] gave.
pub struct Stepped {
    /// A batch for `/maddpg/transitions`: its episode ended, or it reached its size.
    pub batch: Option<TransitionBatch>,
    /// The episode this step ended, with its progress line.
    pub episode: Option<(Episode, String)>,
}

impl GameStream {
    /// The stream of `env`'s episodes, its transitions named `stream_id`.
    pub fn new(env: Env, stream_id: String) -> Self {
        let dims = env.game().obs_dims();
        let mut stream = Self {
            obs64: vec![0.0; dims.iter().copied().max().unwrap_or(0)],
            obs: Vec::with_capacity(dims.iter().sum()),
            next_obs: Vec::with_capacity(dims.iter().sum()),
            env,
            stream_id,
            batch: TransitionBatch::default(),
            sim_step: 0,
            endings: EndingCounts::default(),
            ended: false,
        };
        encode_all(&stream.env, &mut stream.obs64, &mut stream.obs);
        stream
    }

    /// The game as it stands: after the last step (an ended episode's last state, until
    /// the next `meta` or `step`).
    pub fn env(&self) -> &Env {
        &self.env
    }

    fn start_next_episode_if_ended(&mut self) {
        if std::mem::take(&mut self.ended) {
            self.env.reset();
            encode_all(&self.env, &mut self.obs64, &mut self.obs);
        }
    }

    /// Agent `agent`'s network input for the next step.
    pub fn input(&self, agent: usize) -> &[f32] {
        let dims = self.env.game().obs_dims();
        let start: usize = dims[..agent].iter().sum();
        &self.obs[start..start + dims[agent]]
    }

    /// Steps taken since the start (the simulated clock's tick).
    pub fn sim_step(&self) -> u64 {
        self.sim_step
    }

    /// Where the next step's observations sit: their stamp, episode and step (a new
    /// episode begins here when the last one ended).
    pub fn meta(&mut self) -> StepMeta {
        self.start_next_episode_if_ended();
        StepMeta {
            stamp: stamp_of(self.sim_step),
            episode: self.env.episode(),
            step: self.env.step_in_episode(),
            stream_id: self.stream_id.clone(),
        }
    }

    /// Steps the game with every agent's control; batches the transition (a batch is full
    /// at `per_message` or at its episode's end) and starts the next episode when one ends.
    pub fn step(&mut self, controls: &[Control], per_message: usize) -> Stepped {
        self.start_next_episode_if_ended();
        let episode = self.env.episode();
        let result = self.env.step(controls);
        let rewards = result.train_rewards.iter().map(|&r| r as f32).collect();
        let original_rewards = result.rewards.iter().map(|&r| r as f32).collect();
        let (done, episode_over, outcome) = (result.done, result.episode_over, result.outcome);
        self.sim_step += 1;
        encode_all(&self.env, &mut self.obs64, &mut self.next_obs);
        self.batch.transitions.push(Transition {
            stream_id: self.stream_id.clone(),
            episode,
            step: self.env.step_in_episode(),
            obs_dims: self
                .env
                .game()
                .obs_dims()
                .iter()
                .map(|&d| d as u32)
                .collect(),
            obs: self.obs.clone(),
            next_obs: self.next_obs.clone(),
            actions: controls
                .iter()
                .flat_map(|c| [c.0.x as f32, c.0.y as f32])
                .collect(),
            rewards,
            original_rewards,
            done,
            episode_over,
        });
        let batch = (episode_over || self.batch.transitions.len() >= per_message)
            .then(|| std::mem::take(&mut self.batch));
        let episode = outcome.map(|o| {
            self.endings.count(&o.ending);
            let line = progress_line(&o, &self.endings);
            (Episode::from_outcome(&self.stream_id, &o), line)
        });
        self.ended = episode.is_some();
        std::mem::swap(&mut self.obs, &mut self.next_obs);
        Stepped { batch, episode }
    }

    /// Ends the episode now (`~/reset`) and begins the next at the next `meta` or `step`:
    /// the ended episode's number, and its open batch to send. A reset episode has no
    /// `Episode` message and its last transition no `episode_over`: it did not end in the game.
    pub fn reset_episode(&mut self) -> (u64, Option<TransitionBatch>) {
        // An episode that has just ended in the game is not ended twice: its successor
        // begins next anyway, and skipping one would play another seed's episode.
        if !self.ended {
            self.ended = true;
        }
        (self.env.episode(), self.flush())
    }

    /// Steps batched but not sent yet.
    pub fn unsent(&self) -> u64 {
        self.batch.transitions.len() as u64
    }

    /// The transitions not yet sent, if any (at the end of a run).
    pub fn flush(&mut self) -> Option<TransitionBatch> {
        (!self.batch.transitions.is_empty()).then(|| std::mem::take(&mut self.batch))
    }
}

/// Every agent's network input, concatenated in agent order, into `out`.
fn encode_all(env: &Env, obs64: &mut [f64], out: &mut Vec<f32>) {
    out.clear();
    for (i, &d) in env.game().obs_dims().iter().enumerate() {
        env.observe(AgentId(i), &mut obs64[..d]);
        out.extend(obs64[..d].iter().map(|&v| v as f32));
    }
}

/// The stream id of world `w` of a simulator whose stream is `base`: `base` itself for
/// world 0 (so one world is the stream it always was), `base/w` for the others.
pub fn world_stream_id(base: &str, w: usize) -> String {
    if w == 0 {
        base.to_string()
    } else {
        format!("{base}/{w}")
    }
}

/// A simulator's worlds, stepped together at one clock: world `w` plays its own episode
/// stream, and the worlds share one budget of episodes, so N worlds play as many
/// episodes as one would (a world that needs a new episode when the budget is spent
/// stops). One world is the per-robot simulator of old, step for step.
pub struct Worlds {
    streams: Vec<GameStream>,
    /// By world: an episode of its is under way. A world without one begins one at the
    /// next [`Self::plan`] if the budget allows, and otherwise waits (it may grow).
    playing: Vec<bool>,
    /// Episodes begun over all worlds (a reset's successor replaces, does not add).
    begun: u64,
    /// Steps of the simulator: its clock's tick.
    tick: u64,
    /// The worlds that step next, ascending (refreshed by `plan`).
    active: Vec<usize>,
    /// What the worlds' last step gave, by world (drained by the caller).
    stepped: Vec<(usize, Stepped)>,
}

impl Worlds {
    /// The worlds of `envs` (world `w` is `envs[w]`), their streams named after `base`.
    pub fn new(envs: Vec<Env>, base: &str) -> Self {
        let n = envs.len();
        Self {
            streams: envs
                .into_iter()
                .enumerate()
                .map(|(w, env)| GameStream::new(env, world_stream_id(base, w)))
                .collect(),
            playing: vec![false; n],
            begun: 0,
            tick: 0,
            active: Vec::with_capacity(n),
            stepped: Vec::with_capacity(n),
        }
    }

    /// How many worlds there are.
    pub fn len(&self) -> usize {
        self.streams.len()
    }

    /// Whether there are no worlds (never, for a simulator).
    pub fn is_empty(&self) -> bool {
        self.streams.is_empty()
    }

    /// World `w`.
    pub fn world(&self, w: usize) -> &GameStream {
        &self.streams[w]
    }

    /// World `w`, to reset its episode (`~/reset`).
    pub fn world_mut(&mut self, w: usize) -> &mut GameStream {
        &mut self.streams[w]
    }

    /// The stream ids of every world, in world order.
    pub fn stream_ids(&self) -> impl Iterator<Item = &str> {
        self.streams.iter().map(|s| s.stream_id.as_str())
    }

    /// Steps taken by the simulator (its clock's tick; each steps every playing world).
    pub fn sim_step(&self) -> u64 {
        self.tick
    }

    /// Where world 0's next step sits (the per-robot topics' world, the one shown), as
    /// the last [`Self::plan`] left it, at the simulator's stamp (a world that sat idle
    /// has fallen behind the clock; an idle world 0 still shows its last episode).
    pub fn meta(&self) -> StepMeta {
        let world = &self.streams[0];
        StepMeta {
            stamp: self.stamp(),
            episode: world.env.episode(),
            step: world.env.step_in_episode(),
            stream_id: world.stream_id.clone(),
        }
    }

    /// The stamp of the next step's observations.
    pub fn stamp(&self) -> Time {
        stamp_of(self.tick)
    }

    /// Begins an episode in every world that needs one while `episodes` (0: no end)
    /// allows, and gives the worlds that step next, ascending: none once every world has
    /// run out of episodes.
    pub fn plan(&mut self, episodes: u64) -> &[usize] {
        self.active.clear();
        for w in 0..self.streams.len() {
            if !self.playing[w] && (episodes == 0 || self.begun < episodes) {
                self.begun += 1;
                self.playing[w] = true;
            }
            if self.playing[w] {
                self.streams[w].start_next_episode_if_ended();
                self.active.push(w);
            }
        }
        &self.active
    }

    /// The worlds that step next (as the last `plan` gave them).
    pub fn active(&self) -> &[usize] {
        &self.active
    }

    /// Steps every active world with its agents' controls (`controls[w * agents + i]`
    /// for world `w`'s agent `i`): what each gave is in [`Self::take_stepped`].
    pub fn step(&mut self, controls: &[Control], per_message: usize) {
        let agents = controls.len() / self.streams.len().max(1);
        self.stepped.clear();
        for &w in &self.active {
            let stream = &mut self.streams[w];
            let stepped = stream.step(&controls[w * agents..(w + 1) * agents], per_message);
            if stepped.episode.is_some() {
                self.playing[w] = false;
            }
            self.stepped.push((w, stepped));
        }
        self.tick += 1;
    }

    /// What the last step gave, by world: batches to send and episodes that ended.
    pub fn take_stepped(&mut self) -> std::vec::Drain<'_, (usize, Stepped)> {
        self.stepped.drain(..)
    }

    /// Steps batched but not sent yet, over all worlds.
    pub fn unsent(&self) -> u64 {
        self.streams.iter().map(GameStream::unsent).sum()
    }

    /// The transitions not yet sent, world by world (at the end of a run).
    pub fn flush(&mut self) -> impl Iterator<Item = TransitionBatch> + '_ {
        self.streams.iter_mut().filter_map(GameStream::flush)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use maddpg_learn::settings::TrainParams;
    use maddpg_world::GameName;

    fn simple_env(seed: u64) -> Env {
        let mut settings = TrainParams::for_game(GameName::Simple);
        settings.seed = seed;
        maddpg_learn::train::game_stream(&settings, 0).unwrap()
    }

    fn simple_stream() -> GameStream {
        GameStream::new(simple_env(0), "s".into())
    }

    #[test]
    fn a_game_stream_batches_each_episode_and_chains_its_observations() {
        let mut g = simple_stream();
        let mut batches = Vec::new();
        let mut episodes = Vec::new();
        for _ in 0..50 {
            let meta = g.meta();
            assert_eq!(meta.stamp, stamp_of(g.sim_step()));
            let stepped = g.step(&[Control::ZERO], 10);
            batches.extend(stepped.batch);
            episodes.extend(stepped.episode);
        }
        // 25-step episodes in batches of at most 10, never across an episode's end.
        let sizes: Vec<usize> = batches.iter().map(|b| b.transitions.len()).collect();
        assert_eq!(sizes, [10, 10, 5, 10, 10, 5]);
        assert_eq!(episodes.len(), 2);
        assert!(episodes[1].1.contains("so far"), "{}", episodes[1].1);
        let all: Vec<&Transition> = batches.iter().flat_map(|b| &b.transitions).collect();
        for (k, t) in all.iter().enumerate() {
            assert_eq!(t.episode, k as u64 / 25);
            assert_eq!(t.step, k as u32 % 25 + 1);
            assert_eq!(t.episode_over, t.step == 25);
        }
        for w in all.windows(2) {
            if !w[0].episode_over {
                assert_eq!(
                    w[0].next_obs, w[1].obs,
                    "a step starts where the last ended"
                );
            } else {
                assert_ne!(w[0].next_obs, w[1].obs, "a new episode starts afresh");
            }
        }
        assert!(g.flush().is_none(), "every step was sent");
    }

    #[test]
    fn an_ended_episode_shows_its_last_state_until_the_next_begins() {
        let mut g = simple_stream();
        for _ in 0..25 {
            g.meta();
            g.step(&[Control::ZERO], 25);
        }
        assert_eq!(
            g.env().step_in_episode(),
            25,
            "the ended episode, for odometry"
        );
        let meta = g.meta();
        assert_eq!((meta.episode, meta.step), (1, 0));
        g.step(&[Control::ZERO], 25);
        assert_eq!(g.flush().map(|b| b.transitions.len()), Some(1));
    }

    #[test]
    fn a_reset_ends_the_episode_and_sends_its_open_batch() {
        let mut g = simple_stream();
        let start = g.meta().episode;
        for _ in 0..3 {
            g.step(&[Control::ZERO], 25);
        }
        let (ended, batch) = g.reset_episode();
        assert_eq!(ended, start);
        let batch = batch.expect("the open batch goes out");
        assert_eq!(batch.transitions.len(), 3);
        assert!(batch.transitions.iter().all(|t| !t.episode_over));
        let next = g.meta();
        assert_eq!((next.episode, next.step), (start + 1, 0));
        assert_eq!(g.unsent(), 0);
        // A reset just after an episode ended in the game skips nothing.
        let mut g = simple_stream();
        let mut steps = 0;
        while g.step(&[Control::ZERO], 25).episode.is_none() {
            steps += 1;
            assert!(steps < 100, "simple's episodes end");
        }
        let (ended, _) = g.reset_episode();
        assert_eq!(ended, start);
        assert_eq!((g.meta().episode, g.meta().step), (start + 1, 0));
    }

    #[test]
    fn progress_lines_count_every_ending() {
        use maddpg_world::Ending;
        let mut o = EndingCounts::default();
        let episode = |episode, ending| EpisodeOutcome {
            episode,
            ending,
            returns: vec![-1.0, 1.0, 1.0],
            final_distance: None,
        };
        let caught = episode(0, Ending::PoacherCaught { step: 12 });
        o.count(&caught.ending);
        assert_eq!(
            progress_line(&caught, &o),
            "episode 1: poacher caught at step 12; returns [-1.00, 1.00, 1.00]; so far 1 caught, 0 captured, 0 timed out"
        );
        let late = episode(1, Ending::TimeOut { steps: 50 });
        o.count(&late.ending);
        o.count(&Ending::AnimalCaptured { animal: 3, step: 7 });
        assert!(
            progress_line(&late, &o).starts_with("episode 2: time-out after 50 steps;")
                && progress_line(&late, &o).ends_with("so far 1 caught, 1 captured, 1 timed out")
        );
    }

    /// Plays every episode `worlds` has under `budget`, with zero controls: the
    /// transitions and finished episodes, by world.
    fn play_out(worlds: &mut Worlds, budget: u64) -> (Vec<Transition>, Vec<(usize, Episode)>) {
        let (mut sent, mut ended) = (Vec::new(), Vec::new());
        let controls = vec![Control::ZERO; worlds.len()];
        while !worlds.plan(budget).is_empty() {
            worlds.step(&controls, 10);
            for (w, stepped) in worlds.take_stepped() {
                sent.extend(stepped.batch.into_iter().flat_map(|b| b.transitions));
                ended.extend(stepped.episode.map(|(e, _)| (w, e)));
            }
            assert!(worlds.sim_step() < 10_000, "the budget ends the worlds");
        }
        sent.extend(worlds.flush().flat_map(|b| b.transitions));
        (sent, ended)
    }

    #[test]
    fn worlds_share_one_budget_and_each_plays_its_own_stream() {
        let mut worlds = Worlds::new((0..3).map(|w| simple_env(w << 48)).collect(), "/sim");
        let ids: Vec<&str> = worlds.stream_ids().collect();
        assert_eq!(ids, ["/sim", "/sim/1", "/sim/2"]);
        let firsts: Vec<Vec<f32>> = (0..3).map(|w| worlds.world(w).input(0).to_vec()).collect();
        assert!(
            firsts[0] != firsts[1] && firsts[1] != firsts[2],
            "own episode streams"
        );
        let (sent, ended) = play_out(&mut worlds, 5);
        // Five episodes of 25 steps over three worlds in lock step: two rounds, the
        // second with only two worlds playing.
        assert_eq!(ended.len(), 5);
        assert_eq!(sent.len(), 5 * 25);
        assert_eq!(worlds.sim_step(), 50);
        let per_world = |w: usize| ended.iter().filter(|(x, _)| *x == w).count();
        assert_eq!((per_world(0), per_world(1), per_world(2)), (2, 2, 1));
        for (w, e) in &ended {
            assert_eq!(e.stream_id, world_stream_id("/sim", *w));
        }
        for w in 0..3 {
            let id = world_stream_id("/sim", w);
            let steps: Vec<u32> = sent
                .iter()
                .filter(|t| t.stream_id == id)
                .map(|t| t.step)
                .collect();
            assert_eq!(steps.len(), 25 * per_world(w), "every step of {id} once");
            assert!(
                steps
                    .iter()
                    .enumerate()
                    .all(|(k, &s)| s == k as u32 % 25 + 1)
            );
        }
        // A larger budget wakes the idle worlds.
        assert_eq!(worlds.plan(7), [0, 1]);
        assert!(worlds.plan(7).len() == 2 && worlds.plan(0).len() == 3);
    }

    #[test]
    fn one_world_is_its_game_stream_step_for_step() {
        let mut worlds = Worlds::new(vec![simple_env(4)], "s");
        let mut alone = GameStream::new(simple_env(4), "s".into());
        let mut budgeted = Vec::new();
        while !worlds.plan(3).is_empty() {
            let meta = worlds.meta();
            assert_eq!(meta, alone.meta());
            worlds.step(&[Control(maddpg_world::Vec2::new(0.5, -0.2))], 25);
            let mine = alone.step(&[Control(maddpg_world::Vec2::new(0.5, -0.2))], 25);
            let (_, stepped) = worlds.take_stepped().next().expect("world 0 stepped");
            assert_eq!(stepped.batch, mine.batch);
            assert_eq!(
                stepped.episode.map(|e| e.0),
                mine.episode.as_ref().map(|e| e.0.clone())
            );
            budgeted.extend(mine.episode);
        }
        assert_eq!(budgeted.len(), 3);
        assert_eq!(worlds.sim_step(), alone.sim_step());
    }

    #[test]
    fn each_world_steps_with_its_own_agents_controls_and_the_clock_goes_on_when_world_0_idles() {
        use maddpg_world::{GameName, Vec2};
        // Episodes of 5, 9 and 12 steps and a budget of 4: world 0 plays two, then idles
        // from step 10 while world 2 plays on to 12.
        let envs = [5, 9, 12]
            .iter()
            .enumerate()
            .map(|(w, &len)| Env::new(GameName::RangerPoacherUav, w as u64, len))
            .collect();
        let mut worlds = Worlds::new(envs, "/sim");
        let u = |w: usize, i: usize| Control(Vec2::new(0.1 * w as f64, 0.25 * i as f64 - 0.5));
        let controls: Vec<Control> = (0..3).flat_map(|w| (0..3).map(move |i| u(w, i))).collect();
        let mut sent = Vec::new();
        let mut idle_seen = false;
        while !worlds.plan(4).is_empty() {
            if !worlds.active().contains(&0) {
                idle_seen = true;
                let meta = worlds.meta();
                assert_eq!(meta.stamp, stamp_of(worlds.sim_step()), "the clock's stamp");
                assert_eq!(
                    (meta.episode, meta.step),
                    (1, 5),
                    "world 0's last episode, ended"
                );
            }
            worlds.step(&controls, 50);
            for (_, stepped) in worlds.take_stepped() {
                sent.extend(stepped.batch.into_iter().flat_map(|b| b.transitions));
            }
        }
        assert!(idle_seen, "world 0 idled while world 2 played");
        assert_eq!(worlds.sim_step(), 12);
        for w in 0..3 {
            let id = world_stream_id("/sim", w);
            let want: Vec<f32> = (0..3)
                .flat_map(|i| [u(w, i).0.x as f32, u(w, i).0.y as f32])
                .collect();
            let mine: Vec<&Transition> = sent.iter().filter(|t| t.stream_id == id).collect();
            assert_eq!(mine.len(), [10, 9, 12][w], "{id}");
            assert!(
                mine.iter().all(|t| t.actions == want),
                "{id} took its own controls"
            );
        }
    }
}
