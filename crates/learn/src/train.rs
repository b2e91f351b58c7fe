//! The in-process trainer: the game and the learner in one loop, as the original `train.py`.

use std::time::Instant;

use maddpg_world::policy::{BuiltinPolicy, Policy};
use maddpg_world::{AgentId, Control, Env, EpisodeOutcome, Vec2};

use crate::LearnError;
use crate::curve::{Block, RewardLog};
use crate::maddpg::{Action, Maddpg, UpdateStats};
use crate::policy_file::{PolicySet, PolicySource, read_policy_file};
use crate::select::{LearnedPolicy, Selection, Validation};
use crate::settings::{RewardChoice, TrainParams};

/// What the trainer reports while it runs.
pub trait TrainObserver {
    /// An episode ended.
    fn episode(&mut self, _outcome: &EpisodeOutcome, _train_step: u64) {}
    /// A learning-curve block closed.
    fn block(&mut self, _block: &Block, _learner: &Maddpg) {}
    /// An update round ran.
    fn update(&mut self, _stats: &UpdateStats) {}
    /// A learning team was validated (`select_every`).
    fn validated(&mut self, _validation: &Validation) {}
}

impl TrainObserver for () {}

/// Calls `f` with `rows` as a slice of slices, kept on the stack for the games' few
/// agents so that the step loop does not allocate.
fn with_slices<R>(rows: &[Vec<f32>], f: impl FnOnce(&[&[f32]]) -> R) -> R {
    const ON_STACK: usize = 8;
    if rows.len() <= ON_STACK {
        let mut refs: [&[f32]; ON_STACK] = [&[]; ON_STACK];
        for (r, row) in refs.iter_mut().zip(rows) {
            *r = row;
        }
        f(&refs[..rows.len()])
    } else {
        f(&rows.iter().map(Vec::as_slice).collect::<Vec<_>>())
    }
}

fn check(params: &TrainParams) -> Result<(), LearnError> {
    params
        .validate()
        .map_err(|e| LearnError::Config(e.to_string()))
}

/// The learning side of a run, fed with experience from anywhere (the in-process
/// [`Trainer`]'s game, or the simulators of a ROS 2 graph): the learner, the step count
/// that schedules its updates, and the learning curves.
pub struct Learning {
    settings: TrainParams,
    learner: Maddpg,
    log: RewardLog,
    shaped_log: Option<RewardLog>,
    train_step: u64,
    block_start: Instant,
    selection: Option<Selection>,
}

impl Learning {
    /// A fresh run.
    pub fn new(settings: TrainParams) -> Result<Self, LearnError> {
        check(&settings)?;
        let dims = settings.scenario.obs_dims();
        let mut learner = Maddpg::new(
            dims,
            &settings.algorithms(),
            settings.learner_config(),
            settings.seed,
        )?;
        if !settings.warm_start.is_empty() {
            let bad = |e: &dyn std::fmt::Display| {
                LearnError::Config(format!("warm_start {}: {e}", settings.warm_start))
            };
            if crate::run::is_stage_file(&settings.warm_start) {
                return Err(bad(
                    &"a parameter file is a stage to train first, which maddpg train does; \
                     to start from it here, train it first (maddpg train --config FILE --out DIR) and give DIR",
                ));
            }
            // The read error names the file already.
            let from = crate::run::read_checkpoint(std::path::Path::new(&settings.warm_start))
                .map_err(|e| LearnError::Config(format!("warm_start: {e}")))?;
            if from.params.scenario != settings.scenario {
                return Err(bad(&format!(
                    "it is a run of {}, this run plays {}; start from a run of the same game",
                    from.params.scenario, settings.scenario
                )));
            }
            learner
                .warm_start_from(&from.learner)
                .map_err(|e| bad(&e))?;
        }
        learner.replay_mirrored(settings.mirror())?;
        let log = RewardLog::new(dims.len(), settings.save_rate);
        let shaped = (settings.reward == RewardChoice::Shaped).then(|| log.clone());
        Self::assemble(settings, learner, log, shaped, 0)
    }

    /// Continues a run from its learner, curves and step count (a checkpoint's contents).
    /// The replay buffer starts empty and warms up again.
    pub fn resume(
        settings: TrainParams,
        mut learner: Maddpg,
        log: RewardLog,
        shaped_log: Option<RewardLog>,
        train_step: u64,
    ) -> Result<Self, LearnError> {
        check(&settings)?;
        if learner.obs_dims() != settings.scenario.obs_dims() {
            return Err(LearnError::Checkpoint(format!(
                "learner observation sizes {:?} do not fit game '{}' ({:?})",
                learner.obs_dims(),
                settings.scenario,
                settings.scenario.obs_dims()
            )));
        }
        // The learner's algorithms are its own (a scripted agent stores more per row): a
        // changed good_policy or adv_policy cannot take effect, so it is refused.
        let wanted = settings.algorithms();
        let had = (0..wanted.len())
            .map(|i| learner.algorithm(i))
            .collect::<Result<Vec<_>, _>>()?;
        if had != wanted {
            return Err(LearnError::Checkpoint(format!(
                "the checkpoint's agents play {had:?}, the parameters ask for {wanted:?}; resume with the run's own good_policy and adv_policy"
            )));
        }
        let shaped_log = match settings.reward {
            RewardChoice::Shaped => Some(shaped_log.unwrap_or_else(|| log.clone())),
            RewardChoice::Original => None,
        };
        learner.replay_mirrored(settings.mirror())?;
        let mut learning = Self::assemble(settings, learner, log, shaped_log, train_step)?;
        // The checkpoint holds the rate of its last update; the parameters say what it is now.
        let lr = learning.scheduled_lr();
        learning.learner.set_lr(lr)?;
        Ok(learning)
    }

    fn assemble(
        settings: TrainParams,
        learner: Maddpg,
        log: RewardLog,
        shaped_log: Option<RewardLog>,
        train_step: u64,
    ) -> Result<Self, LearnError> {
        let selection = if settings.select_every > 0 {
            Some(Selection::new(&settings, &learner)?)
        } else {
            None
        };
        Ok(Self {
            settings,
            learner,
            log,
            shaped_log,
            train_step,
            block_start: Instant::now(),
            selection,
        })
    }

    /// Continues the validations of a resumed run (its checkpoint's selection). A run
    /// without `select_every` ignores them, and one that measures them another way
    /// (`select_seed`, `select_episodes`, `max_episode_len`) starts them again, since
    /// its scores would not compare with the earlier ones.
    pub fn restore_selection(&mut self, selection: Selection) -> Result<(), LearnError> {
        selection.check(&self.learner)?;
        if let Some(own) = &self.selection
            && own.measure == selection.measure
        {
            self.selection = Some(selection);
        }
        Ok(())
    }

    /// The learning rate `lr_end` schedules for now: from `lr` at the first episode to
    /// `lr_end` at the last, linear in the episodes done.
    pub fn scheduled_lr(&self) -> f32 {
        let s = &self.settings;
        if s.lr_end <= 0.0 {
            return s.lr;
        }
        let done = (self.episodes_done() as f64 / s.episodes as f64).min(1.0);
        (f64::from(s.lr) + (f64::from(s.lr_end) - f64::from(s.lr)) * done) as f32
    }

    /// The validations so far and the actors they keep, when the run has `select_every`.
    pub fn selection(&self) -> Option<&Selection> {
        self.selection.as_ref()
    }

    /// Validates the learning teams when the episodes finished are a multiple of
    /// `select_every` and they were not validated there yet (see [`crate::select`]);
    /// returns what it measured.
    pub fn validate_if_due(&mut self) -> Result<Vec<Validation>, LearnError> {
        let episode = self.episodes_done();
        let Some(selection) = &mut self.selection else {
            return Ok(Vec::new());
        };
        let done = selection
            .history
            .last()
            .is_some_and(|v| v.episode == episode);
        if episode == 0 || !episode.is_multiple_of(self.settings.select_every) || done {
            return Ok(Vec::new());
        }
        selection.validate(&self.settings, &self.learner, episode)
    }

    /// The parameters of this run.
    pub fn settings(&self) -> &TrainParams {
        &self.settings
    }

    /// The learner.
    pub fn learner(&self) -> &Maddpg {
        &self.learner
    }

    /// The learning curve so far.
    pub fn log(&self) -> &RewardLog {
        &self.log
    }

    /// The learning curve of the shaped reward, when training on it.
    pub fn shaped_log(&self) -> Option<&RewardLog> {
        self.shaped_log.as_ref()
    }

    /// Environment steps taken.
    pub fn train_step(&self) -> u64 {
        self.train_step
    }

    /// Finished episodes.
    pub fn episodes_done(&self) -> u64 {
        self.log.episodes_done()
    }

    /// Agent `i`'s action for its network input `obs` (exploring or not).
    pub fn act(&mut self, i: usize, obs: &[f32], explore: bool) -> Result<Action, LearnError> {
        self.learner.act(i, obs, explore)
    }

    /// One step of experience of every agent: stores the transition with the reward
    /// trained on (and each scripted agent's control at `next_obs`, in id order), counts
    /// the step and runs an update round when one is due.
    #[allow(clippy::too_many_arguments)]
    pub fn record_step(
        &mut self,
        obs: &[&[f32]],
        actions: &[Action],
        train_rewards: &[f32],
        next_obs: &[&[f32]],
        done: bool,
        next_scripted: &[[f32; 2]],
        observer: &mut dyn TrainObserver,
    ) -> Result<Option<UpdateStats>, LearnError> {
        self.learner.store_with_scripted(
            obs,
            actions,
            train_rewards,
            next_obs,
            done,
            next_scripted,
        )?;
        self.train_step += 1;
        if self.settings.lr_end > 0.0 {
            self.learner.set_lr(self.scheduled_lr())?;
        }
        let stats = self.learner.update(self.train_step);
        if let Some(stats) = &stats {
            observer.update(stats);
        }
        Ok(stats)
    }

    /// Adds rewards of every agent to the open episode of the curves: the game's
    /// `original` ones, and the `shaped` ones when training on the shaped reward.
    pub fn add_rewards(&mut self, original: &[f64], shaped: &[f64]) {
        self.log.add_step(original);
        if let Some(l) = &mut self.shaped_log {
            l.add_step(shaped);
        }
    }

    /// Closes the open episode of the curves (its outcome, when known, goes to the
    /// observer); returns whether a curve block closed with it.
    pub fn end_episode(
        &mut self,
        outcome: Option<&EpisodeOutcome>,
        observer: &mut dyn TrainObserver,
    ) -> bool {
        if let Some(o) = outcome {
            observer.episode(o, self.train_step);
        }
        let secs = self.block_start.elapsed().as_secs_f64();
        if let Some(l) = &mut self.shaped_log {
            l.end_episode(self.train_step, secs);
        }
        match self.log.end_episode(self.train_step, secs) {
            Some(block) => {
                self.block_start = Instant::now();
                observer.block(block, &self.learner);
                true
            }
            None => false,
        }
    }
}

/// An agent that plays its game's scripted baseline (`Algorithm::Scripted`, or a
/// demonstrating team's episode): the script, and the control it chose for the state to
/// come, so it acts once per state and its memory stays the one it plays with.
struct ScriptedAgent {
    agent: AgentId,
    /// The script, then agent `agent`'s player of each `opponent_pool` entry.
    players: Vec<Box<dyn Policy>>,
    /// Which of `players` plays this episode.
    playing: usize,
    next: Option<Control>,
}

impl ScriptedAgent {
    /// Agent `i` of the run's game, playing `script`, or in some episodes one of `pool`.
    fn new(settings: &TrainParams, i: usize, script: BuiltinPolicy, pool: &[Opponent]) -> Self {
        // Random players get a seed each, apart from the seed's own stream 0.
        let seed = settings.seed.wrapping_add(1 + i as u64);
        let game = settings.scenario;
        let mut players = vec![script.build(game, AgentId(i), seed)];
        for opponent in pool {
            players.push(match opponent {
                Opponent::Builtin(b) => b.build(game, AgentId(i), seed),
                // read_opponent_pool checked that every file has an actor for every agent.
                Opponent::Learned(set) => match set.policies.get(i) {
                    Some(actor) => Box::new(LearnedPolicy::new(actor.clone(), false, seed)),
                    None => script.build(game, AgentId(i), seed),
                },
            });
        }
        Self {
            agent: AgentId(i),
            players,
            playing: 0,
            next: None,
        }
    }

    /// The player of this episode.
    fn player(&mut self) -> &mut dyn Policy {
        self.players[self.playing].as_mut()
    }

    /// The control for the state the env is in now (the one chosen at the last step's
    /// end, or, at an episode's start, the script's first choice).
    fn control(&mut self, env: &Env) -> Control {
        match self.next.take() {
            Some(u) => u,
            None => {
                let obs = env.game().observation(self.agent);
                self.player().act(&obs)
            }
        }
    }

    /// Chooses the control for the state the env is in now, to play next.
    fn choose_next(&mut self, env: &Env) -> [f32; 2] {
        let obs = env.game().observation(self.agent);
        let u = self.player().act(&obs);
        self.next = Some(u);
        [u.0.x as f32, u.0.y as f32]
    }

    /// A new episode, played by `players[member]` (the script when out of range).
    fn reset(&mut self, member: usize) {
        self.playing = if member < self.players.len() {
            member
        } else {
            0
        };
        self.player().reset();
        self.next = None;
    }
}

/// Which of the scripted team's players (0 the script, `k` the `k`th `opponent_pool`
/// file) plays episode `episode`: a uniform draw from the run's seed and the episode
/// alone, so a resumed run meets the opponents the uninterrupted one meets.
fn pool_member(seed: u64, episode: u64, pool: usize) -> usize {
    use rand::Rng;
    if pool == 0 {
        return 0;
    }
    // Apart from every other use of the seed (the demonstrations' stream is 0xde30).
    const STREAM: u64 = 0x9001;
    episode_draws(seed, STREAM, episode).random_range(0..=pool)
}

/// The generator of the draws made for episode `episode` on stream `stream` of `seed`: a
/// function of those alone, so a resumed run draws what the uninterrupted one drew. Each
/// episode has 4 words (two `f64` or one small range draw).
fn episode_draws(seed: u64, stream: u64, episode: u64) -> rand_chacha::ChaCha8Rng {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng.set_word_pos(u128::from(episode) * 4);
    rng
}

/// One entry of `opponent_pool`, read.
enum Opponent {
    /// A built-in player (`scripted`, `idle`, `random`).
    Builtin(BuiltinPolicy),
    /// The actors of a policy file.
    Learned(PolicySet),
}

/// The `opponent_pool` entries; each file checked to hold an actor of this game for every
/// agent.
fn read_opponent_pool(settings: &TrainParams) -> Result<Vec<Opponent>, LearnError> {
    let dims = settings.scenario.obs_dims();
    settings
        .opponent_pool
        .iter()
        .map(|entry| {
            let path = match entry.parse::<PolicySource>() {
                Ok(PolicySource::Builtin(b)) => return Ok(Opponent::Builtin(b)),
                Ok(PolicySource::Run(path)) => path,
                Err(e) => return Err(LearnError::Config(format!("opponent_pool: {e}"))),
            };
            let set = read_policy_file(&path)
                .map_err(|e| LearnError::Config(format!("opponent_pool: {e}")))?;
            let fits = set.scenario == settings.scenario
                && set.policies.len() == dims.len()
                && set.policies.iter().zip(dims).all(|(p, &d)| p.obs_dim() == d);
            if !fits {
                return Err(LearnError::Config(format!(
                    "opponent_pool: {entry} holds {} policies of '{}', and this run plays '{}' with {} agents; give policy files trained on this game",
                    set.policies.len(),
                    set.scenario,
                    settings.scenario,
                    dims.len()
                )));
            }
            // A run in which the pooled agents played their script holds untrained actors.
            // Its params.yaml says who learned; the checkpoint would say it too, at the cost
            // of reading every network and optimiser.
            let params_file = path.join("params.yaml");
            if params_file.is_file() {
                let source = crate::settings::resolve(
                    Some(&params_file),
                    crate::run::TRAINER_NODE,
                    &Default::default(),
                )
                .map_err(|e| LearnError::Config(format!("opponent_pool: {e}")))?;
                let learned = source.algorithms();
                let pooled = settings.algorithms().into_iter().enumerate();
                for (i, _) in pooled.filter(|(_, a)| !a.learns()) {
                    if !learned.get(i).is_some_and(|a| a.learns()) {
                        return Err(LearnError::Config(format!(
                            "opponent_pool: agent {i} played its script in {entry}, so its actors there never trained; give a run in which it learned"
                        )));
                    }
                }
            }
            Ok(Opponent::Learned(set))
        })
        .collect()
}

/// The agents of teams that demonstrate their script in some episodes
/// (`good_demo_rate`, `adv_demo_rate`): the episodes are drawn from the run's seed and the
/// episode's index, so a resumed run draws the same ones.
struct Demonstrations {
    /// Each learning agent of a demonstrating team, with its script.
    agents: Vec<ScriptedAgent>,
    /// Each agent's team (adversary or not) and the share of episodes it demonstrates,
    /// beside `agents`.
    teams: Vec<(bool, f64)>,
    /// Whether each agent's team plays its script in the open episode.
    now: Vec<bool>,
    seed: u64,
}

impl Demonstrations {
    /// Stream of the seed's generator the draws use, apart from every other use of the seed.
    const STREAM: u64 = 0xde30;

    fn new(settings: &TrainParams, learner: &Maddpg) -> Self {
        let (mut agents, mut teams) = (Vec::new(), Vec::new());
        for i in 0..settings.scenario.obs_dims().len() {
            let adversary = i < settings.num_adversaries;
            let rate = if adversary {
                settings.adv_demo_rate
            } else {
                settings.good_demo_rate
            };
            if rate > 0.0 && !learner.is_scripted(i).unwrap_or(true) {
                agents.push(ScriptedAgent::new(
                    settings,
                    i,
                    BuiltinPolicy::Scripted,
                    &[],
                ));
                teams.push((adversary, rate));
            }
        }
        let now = vec![false; agents.len()];
        Self {
            agents,
            teams,
            now,
            seed: settings.seed,
        }
    }

    /// Draws which teams demonstrate in episode `episode` (one draw per team).
    fn draw(&mut self, episode: u64) {
        use rand::Rng;
        if self.agents.is_empty() {
            return;
        }
        let mut rng = episode_draws(self.seed, Self::STREAM, episode);
        let (adv, good): (f64, f64) = (rng.random(), rng.random());
        for (now, &(adversary, rate)) in self.now.iter_mut().zip(&self.teams) {
            *now = if adversary { adv } else { good } < rate;
        }
        self.agents.iter_mut().for_each(|a| a.reset(0));
    }

    /// The script's control for agent `i` in this state, when its team demonstrates now.
    fn control(&mut self, i: usize, env: &Env) -> Option<Control> {
        let k = self.agents.iter().position(|s| s.agent.0 == i)?;
        self.now[k].then(|| self.agents[k].control(env))
    }
}

/// The game and the learning of one in-process training run, as the original `train.py`.
pub struct Trainer {
    env: Env,
    learning: Learning,
    scripted: Vec<ScriptedAgent>,
    demos: Demonstrations,
    next_scripted: Vec<[f32; 2]>,
    obs: Vec<Vec<f32>>,
    next_obs: Vec<Vec<f32>>,
    obs64: Vec<f64>,
    actions: Vec<Action>,
    controls: Vec<Control>,
    rewards: Vec<f32>,
    original: Vec<f64>,
    shaped: Vec<f64>,
}

impl Trainer {
    /// A fresh run.
    pub fn new(settings: TrainParams) -> Result<Self, LearnError> {
        Self::around(Learning::new(settings)?)
    }

    /// Continues a run from its learner, curves and step count (a checkpoint's contents).
    /// The replay buffer starts empty and warms up again.
    pub fn resume(
        settings: TrainParams,
        learner: Maddpg,
        log: RewardLog,
        shaped_log: Option<RewardLog>,
        train_step: u64,
    ) -> Result<Self, LearnError> {
        Self::around(Learning::resume(
            settings, learner, log, shaped_log, train_step,
        )?)
    }

    fn around(learning: Learning) -> Result<Self, LearnError> {
        let env = game_stream(learning.settings(), learning.episodes_done())?;
        let dims = learning.settings().scenario.obs_dims();
        let n = dims.len();
        let settings = learning.settings();
        let pool = read_opponent_pool(settings)?;
        let mut scripted: Vec<ScriptedAgent> = (0..n)
            .filter(|&i| learning.learner().is_scripted(i).unwrap_or(false))
            .map(|i| ScriptedAgent::new(settings, i, settings.scripted_plays, &pool))
            .collect();
        let member = pool_member(settings.seed, learning.episodes_done(), pool.len());
        scripted.iter_mut().for_each(|s| s.reset(member));
        let mut demos = Demonstrations::new(settings, learning.learner());
        demos.draw(learning.episodes_done());
        let mut t = Self {
            env,
            demos,
            learning,
            next_scripted: vec![[0.0; 2]; scripted.len()],
            scripted,
            obs: dims.iter().map(|&d| vec![0.0; d]).collect(),
            next_obs: dims.iter().map(|&d| vec![0.0; d]).collect(),
            obs64: vec![0.0; dims.iter().copied().max().unwrap_or(0)],
            actions: Vec::with_capacity(n),
            controls: vec![Control::ZERO; n],
            rewards: vec![0.0; n],
            original: vec![0.0; n],
            shaped: vec![0.0; n],
        };
        t.observe_into_obs();
        Ok(t)
    }

    /// The learning side: learner, curves, step count.
    pub fn learning(&self) -> &Learning {
        &self.learning
    }

    /// [`Learning::restore_selection`].
    pub fn restore_selection(&mut self, selection: Selection) -> Result<(), LearnError> {
        self.learning.restore_selection(selection)
    }

    /// The parameters of this run.
    pub fn settings(&self) -> &TrainParams {
        self.learning.settings()
    }

    /// The learner.
    pub fn learner(&self) -> &Maddpg {
        self.learning.learner()
    }

    /// The learning curve so far.
    pub fn log(&self) -> &RewardLog {
        self.learning.log()
    }

    /// The learning curve of the shaped reward, when training on it.
    pub fn shaped_log(&self) -> Option<&RewardLog> {
        self.learning.shaped_log()
    }

    /// Environment steps taken.
    pub fn train_step(&self) -> u64 {
        self.learning.train_step()
    }

    /// Finished episodes.
    pub fn episodes_done(&self) -> u64 {
        self.learning.episodes_done()
    }

    fn observe_into(env: &Env, obs64: &mut [f64], out: &mut [Vec<f32>]) {
        for (i, o) in out.iter_mut().enumerate() {
            let buf = &mut obs64[..o.len()];
            env.observe(AgentId(i), buf);
            for (d, s) in o.iter_mut().zip(buf.iter()) {
                *d = *s as f32;
            }
        }
    }

    fn observe_into_obs(&mut self) {
        Self::observe_into(&self.env, &mut self.obs64, &mut self.obs);
    }

    /// One environment step with exploration, storage and (when due) an update round.
    /// Returns the episode's outcome when one ended.
    pub fn step(
        &mut self,
        observer: &mut dyn TrainObserver,
    ) -> Result<Option<EpisodeOutcome>, LearnError> {
        self.actions.clear();
        let mut scripted = self.scripted.iter_mut().peekable();
        for i in 0..self.obs.len() {
            let script = match scripted.next_if(|s| s.agent.0 == i) {
                Some(s) => Some(s.control(&self.env)),
                None => self.demos.control(i, &self.env),
            };
            let a = match script {
                Some(u) => Action::from_control([u.0.x as f32, u.0.y as f32]),
                None => self.learning.act(i, &self.obs[i], true)?,
            };
            let u = a.control();
            self.controls[i] = Control(Vec2::new(f64::from(u[0]), f64::from(u[1])));
            self.actions.push(a);
        }
        let result = self.env.step(&self.controls);
        for (r, &r64) in self.rewards.iter_mut().zip(result.train_rewards) {
            *r = r64 as f32;
        }
        let done = result.done;
        let outcome = result.outcome;
        self.original.copy_from_slice(result.rewards);
        self.shaped.copy_from_slice(result.train_rewards);
        Self::observe_into(&self.env, &mut self.obs64, &mut self.next_obs);
        for (s, u) in self.scripted.iter_mut().zip(&mut self.next_scripted) {
            *u = s.choose_next(&self.env);
        }
        let (learning, actions, rewards) = (&mut self.learning, &self.actions, &self.rewards);
        let next_scripted = &self.next_scripted;
        with_slices(&self.obs, |obs| {
            with_slices(&self.next_obs, |next| {
                learning.record_step(obs, actions, rewards, next, done, next_scripted, observer)
            })
        })?;
        self.learning.add_rewards(&self.original, &self.shaped);
        if let Some(o) = &outcome {
            self.learning.end_episode(Some(o), observer);
            for v in self.learning.validate_if_due()? {
                observer.validated(&v);
            }
            let episode = self.learning.episodes_done();
            let member = pool_member(
                self.settings().seed,
                episode,
                self.settings().opponent_pool.len(),
            );
            self.scripted.iter_mut().for_each(|s| s.reset(member));
            self.demos.draw(episode);
            self.env.reset();
            self.observe_into_obs();
        } else {
            std::mem::swap(&mut self.obs, &mut self.next_obs);
        }
        Ok(outcome)
    }

    /// Trains until `settings.episodes` episodes are done.
    pub fn run(&mut self, observer: &mut dyn TrainObserver) -> Result<(), LearnError> {
        while self.episodes_done() < self.settings().episodes {
            self.step(observer)?;
        }
        Ok(())
    }
}

/// The game of a run as its episode stream from episode `first` on: seeded by the run's
/// seed, with the shaped reward when the run trains on it. The simulator node builds the
/// same stream, so a graph run plays the episodes the in-process run plays.
pub fn game_stream(settings: &TrainParams, first: u64) -> Result<Env, LearnError> {
    let env = Env::starting_at(
        settings.scenario,
        settings.seed,
        settings.max_episode_len,
        first,
    );
    match settings.reward {
        RewardChoice::Original => Ok(env),
        // validate() refuses a shaped reward for a game without one; should it not, the
        // run stops here rather than train on the unshaped reward it did not ask for.
        RewardChoice::Shaped => env
            .with_shaping(settings.shaping_weights(), f64::from(settings.gamma))
            .map_err(|e| LearnError::Config(e.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maddpg::{Algorithm, NetKind};
    use maddpg_nn::replay::Field;
    use maddpg_world::GameName;
    use std::path::Path;

    fn small(game: GameName, reward: RewardChoice) -> TrainParams {
        TrainParams {
            episodes: 24,
            save_rate: 8,
            max_episode_len: 10,
            reward,
            batch_size: 16,
            hidden: vec![8, 8],
            update_every: 5,
            ..TrainParams::for_game(game)
        }
    }

    #[test]
    fn lr_end_lowers_every_learning_rate_linearly_and_changes_the_run() {
        let base = small(GameName::RangerPoacherUav, RewardChoice::Original);
        let p = TrainParams {
            lr: 0.01,
            lr_end: 0.002,
            ..base.clone()
        };
        let mut t = Trainer::new(p).unwrap();
        assert_eq!(t.learning().scheduled_lr(), 0.01);
        while t.episodes_done() < 12 {
            t.step(&mut ()).unwrap();
        }
        // Half way through the episodes, half way down.
        assert!((t.learning().scheduled_lr() - 0.006).abs() < 1e-7);
        t.run(&mut ()).unwrap();
        let lr = t.learner().config().lr;
        assert!((0.002..0.0025).contains(&lr), "{lr}");
        let mut constant = Trainer::new(base).unwrap();
        constant.run(&mut ()).unwrap();
        assert_eq!(constant.learner().config().lr, 0.01);
        let actor = |t: &Trainer| -> Vec<f32> {
            let net = t.learner().policy(0).unwrap().network();
            net.tensors().iter().flat_map(|x| x.data.to_vec()).collect()
        };
        assert_ne!(
            actor(&t),
            actor(&constant),
            "the schedule changes the updates"
        );
        // Resumed, the rate is the parameters' again, not the checkpoint's last one.
        let resumed = |lr_end: f32| {
            let settings = TrainParams {
                lr_end,
                ..t.settings().clone()
            };
            let l = t.learning();
            Learning::resume(
                settings,
                l.learner().clone(),
                l.log().clone(),
                None,
                l.train_step(),
            )
            .unwrap()
            .learner()
            .config()
            .lr
        };
        assert_eq!(resumed(0.0), 0.01);
        assert_eq!(resumed(0.002), t.learning().scheduled_lr());
    }

    fn curve(t: &Trainer) -> Vec<Vec<f64>> {
        t.log().blocks().iter().map(|b| b.agents.clone()).collect()
    }

    #[test]
    fn a_fixed_seed_reproduces_the_run_exactly() {
        let mut a =
            Trainer::new(small(GameName::RangerPoacherUav, RewardChoice::Original)).unwrap();
        let mut b =
            Trainer::new(small(GameName::RangerPoacherUav, RewardChoice::Original)).unwrap();
        a.run(&mut ()).unwrap();
        b.run(&mut ()).unwrap();
        assert!(a.learner().warmed_up(), "updates ran");
        assert_eq!(curve(&a), curve(&b));
        assert_eq!(a.train_step(), b.train_step());
        assert_eq!(a.log().blocks().len(), 3);
        let mut s = small(GameName::RangerPoacherUav, RewardChoice::Original);
        s.seed = 1;
        let mut c = Trainer::new(s).unwrap();
        c.run(&mut ()).unwrap();
        assert_ne!(
            a.train_step(),
            c.train_step(),
            "another seed, other episodes"
        );
    }

    #[test]
    fn a_shaped_reward_the_game_lacks_is_an_error_not_the_unshaped_reward() {
        let mut p = TrainParams::for_game(GameName::Simple);
        p.reward = RewardChoice::Shaped;
        let Err(e) = game_stream(&p, 0) else {
            panic!("simple has no shaped reward, yet a shaped game stream was made");
        };
        assert!(e.to_string().contains("has no shaped reward"), "{e}");
        p.reward = RewardChoice::Original;
        assert!(game_stream(&p, 0).is_ok());
    }

    #[test]
    fn shaping_trains_on_the_shaped_reward_and_reports_the_original() {
        let mut t = Trainer::new(small(GameName::RangerPoacherUav, RewardChoice::Shaped)).unwrap();
        t.run(&mut ()).unwrap();
        let shaped = t.shaped_log().expect("a shaped curve");
        assert_eq!(shaped.blocks().len(), t.log().blocks().len());
        assert_ne!(shaped.finished_totals(), t.log().finished_totals());
        assert!(Trainer::new(small(GameName::Simple, RewardChoice::Shaped)).is_err());
    }

    #[test]
    fn a_scripted_poacher_plays_the_control_it_stored_for_the_next_state() {
        let mut p = small(GameName::RangerPoacherUav, RewardChoice::Original);
        p.adv_policy = Algorithm::Scripted;
        let mut t = Trainer::new(p).unwrap();
        let actor = t.learner().network(0, NetKind::Actor).unwrap().clone();
        t.run(&mut ()).unwrap();
        assert!(t.learner().warmed_up(), "updates ran");
        assert_eq!(t.learner().network(0, NetKind::Actor).unwrap(), &actor);
        let replay = t.learner().replay();
        let get = |row, f| replay.get(row, f).unwrap();
        let mut followed = 0;
        for row in 0..replay.len() - 1 {
            let same_episode = get(row, Field::NextObs(0)) == get(row + 1, Field::Obs(0));
            if same_episode && get(row, Field::Done) == [0.0] {
                assert_eq!(
                    get(row, Field::NextAct(0)),
                    get(row + 1, Field::Act(0)),
                    "row {row}"
                );
                followed += 1;
            }
        }
        assert!(
            followed > replay.len() / 2,
            "{followed} of {}",
            replay.len()
        );
        let mut both = small(GameName::RangerPoacherUav, RewardChoice::Original);
        both.adv_policy = Algorithm::Scripted;
        both.good_policy = Algorithm::Scripted;
        assert!(Trainer::new(both).is_err());
    }

    #[test]
    fn a_team_set_to_play_idle_stands_still_and_the_option_needs_a_scripted_team() {
        let mut p = small(GameName::RangerPoacherUav, RewardChoice::Original);
        p.good_policy = Algorithm::Scripted;
        p.scripted_plays = BuiltinPolicy::Idle;
        let mut t = Trainer::new(p).unwrap();
        t.run(&mut ()).unwrap();
        let replay = t.learner().replay();
        for row in 0..replay.len() {
            // The k-th scripted agent stores the k-th next action.
            for (slot, agent) in [1, 2].into_iter().enumerate() {
                assert_eq!(replay.get(row, Field::Act(agent)).unwrap(), [0.0, 0.0]);
                assert_eq!(replay.get(row, Field::NextAct(slot)).unwrap(), [0.0, 0.0]);
            }
        }
        let mut baseline = small(GameName::RangerPoacherUav, RewardChoice::Original);
        baseline.good_policy = Algorithm::Scripted;
        let mut t = Trainer::new(baseline).unwrap();
        t.run(&mut ()).unwrap();
        let replay = t.learner().replay();
        assert!(
            (0..replay.len()).any(|row| replay.get(row, Field::Act(1)).unwrap() != [0.0, 0.0]),
            "the baseline ranger moves"
        );

        let mut nobody = small(GameName::RangerPoacherUav, RewardChoice::Original);
        nobody.scripted_plays = BuiltinPolicy::Idle;
        let e = nobody.validate().unwrap_err().to_string();
        assert!(
            e.contains("scripted_plays idle") && e.contains("neither team"),
            "{e}"
        );
    }

    #[test]
    fn a_warm_start_begins_the_learners_from_the_earlier_run_and_refuses_other_shapes() {
        let dir = std::env::temp_dir().join(format!("warm-start-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = small(GameName::RangerPoacherUav, RewardChoice::Original);
        let mut t = Trainer::new(first.clone()).unwrap();
        t.run(&mut ()).unwrap();
        crate::run::write_checkpoint(&dir, &first, t.learning()).unwrap();
        // As a checkpoint written before these parameters existed: they take their defaults.
        let file = dir.join("checkpoint.json");
        let mut old: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
        for later in ["good_demo_rate", "adv_demo_rate", "warm_start"] {
            old["params"]
                .as_object_mut()
                .unwrap()
                .remove(later)
                .unwrap();
        }
        std::fs::write(&file, serde_json::to_vec(&old).unwrap()).unwrap();
        let mut next = small(GameName::RangerPoacherUav, RewardChoice::Original);
        next.adv_policy = Algorithm::Scripted;
        next.seed = 7;
        next.warm_start = dir.display().to_string();
        let warm = Trainer::new(next.clone()).unwrap();
        let fresh = Trainer::new(TrainParams {
            warm_start: String::new(),
            ..next.clone()
        })
        .unwrap();
        for kind in [NetKind::Actor, NetKind::Critic, NetKind::TargetActor] {
            for i in [1, 2] {
                let net = |t: &Trainer| t.learner().network(i, kind).unwrap().clone();
                assert_eq!(
                    net(&warm),
                    net(&t),
                    "agent {i} {kind:?} starts from the run"
                );
            }
            // The scripted poacher plays its script: its networks stay this run's own.
            let net = |t: &Trainer| t.learner().network(0, kind).unwrap().clone();
            assert_eq!(net(&warm), net(&fresh));
        }
        assert_eq!(warm.train_step(), 0, "the step count starts over");
        // This run's own learning rate, with the earlier run's optimiser moments.
        let slower = Trainer::new(TrainParams {
            lr: 0.001,
            ..next.clone()
        })
        .unwrap();
        let (actor_opt, critic_opt) = slower.learner().optimizers(1).unwrap();
        let (earlier, _) = t.learner().optimizers(1).unwrap();
        assert_eq!(actor_opt.m(), earlier.m());
        for opt in [actor_opt, critic_opt] {
            assert!((opt.config().lr - 0.001).abs() < 1e-9, "{:?}", opt.config());
        }
        // An agent that played its script in the earlier run has nothing to start from.
        let scripted_first = TrainParams {
            warm_start: String::new(),
            ..next.clone()
        };
        let mut s = Trainer::new(scripted_first.clone()).unwrap();
        s.run(&mut ()).unwrap();
        let from_script = dir.join("from-script");
        std::fs::create_dir_all(&from_script).unwrap();
        crate::run::write_checkpoint(&from_script, &scripted_first, s.learning()).unwrap();
        let e = Trainer::new(TrainParams {
            adv_policy: Algorithm::Maddpg,
            warm_start: from_script.display().to_string(),
            ..next.clone()
        })
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("agent 0 played its script"), "{e}");
        // Nor can a resume change who plays the script.
        let ck = crate::run::read_checkpoint(&from_script).unwrap();
        let e = Learning::resume(
            first.clone(),
            ck.learner,
            ck.log,
            ck.shaped_log,
            ck.train_step,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("resume with the run's own"), "{e}");
        let wider = TrainParams {
            hidden: vec![8, 16],
            ..next
        };
        let e = Trainer::new(wider).err().unwrap().to_string();
        assert!(e.contains("warm_start") && e.contains("agent 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_pool_member_of_an_episode_is_a_uniform_draw_from_the_seed_and_episode_alone() {
        assert!(
            (0..100).all(|e| pool_member(3, e, 0) == 0),
            "no pool, the script"
        );
        let mut count = [0usize; 3];
        for e in 0..3000 {
            count[pool_member(3, e, 2)] += 1;
        }
        assert!(count.iter().all(|&c| (850..1150).contains(&c)), "{count:?}");
        let other: Vec<usize> = (0..64).map(|e| pool_member(4, e, 2)).collect();
        assert_ne!(
            other,
            (0..64).map(|e| pool_member(3, e, 2)).collect::<Vec<_>>()
        );
    }

    #[test]
    fn an_opponent_pool_plays_its_files_actors_in_their_share_of_episodes() {
        let dir = std::env::temp_dir().join(format!("opponent-pool-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let game = GameName::RangerPoacherUav;
        let earlier = Trainer::new(TrainParams {
            seed: 11,
            ..small(game, RewardChoice::Original)
        })
        .unwrap();
        let mut actors: Vec<_> = (0..3)
            .map(|i| earlier.learner().policy(i).unwrap().clone())
            .collect();
        let file = dir.join("poachers.safetensors");
        crate::policy_file::write_policy_file(&file, game, &actors).unwrap();
        let mut p = small(game, RewardChoice::Original);
        p.adv_policy = Algorithm::Scripted;
        p.episodes = 60;
        p.opponent_pool = vec![file.display().to_string()];
        let mut t = Trainer::new(p.clone()).unwrap();
        t.run(&mut ()).unwrap();
        let replay = t.learner().replay();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let (mut episode, mut pooled, mut rows) = (0, 0, 0);
        for row in 0..replay.len() {
            let obs = replay.get(row, Field::Obs(0)).unwrap();
            let act = replay.get(row, Field::Act(0)).unwrap();
            // Each episode is played by the member drawn for its index, from its first step.
            if pool_member(p.seed, episode, 1) == 1 {
                let u = actors[0].act(obs, false, &mut rng).unwrap().control();
                assert_eq!(act, u, "row {row}, episode {episode}: the pool's actor");
                pooled += 1;
            } else {
                assert!(
                    poacher_row_is_scripted(replay, row),
                    "row {row}, episode {episode}"
                );
            }
            rows += 1;
            let last = row + 1 == replay.len();
            let ends = last
                || replay.get(row, Field::Done).unwrap() == [1.0]
                || replay.get(row, Field::NextObs(0)).unwrap()
                    != replay.get(row + 1, Field::Obs(0)).unwrap();
            if ends {
                episode += 1;
            } else {
                // The critics' next control is what the same player plays next.
                assert_eq!(
                    replay.get(row, Field::NextAct(0)).unwrap(),
                    replay.get(row + 1, Field::Act(0)).unwrap(),
                    "row {row}"
                );
            }
        }
        assert_eq!(episode, p.episodes, "every episode is in the replay");
        let share = pooled as f64 / rows as f64;
        assert!(
            (0.25..0.75).contains(&share),
            "{pooled} of {rows} rows pooled"
        );
        // A built-in joins the pool by name: an idle poacher in its share of the episodes.
        let mut t = Trainer::new(TrainParams {
            opponent_pool: vec!["idle".into()],
            ..p.clone()
        })
        .unwrap();
        t.run(&mut ()).unwrap();
        let replay = t.learner().replay();
        let stands = |row| replay.get(row, Field::Act(0)).unwrap() == [0.0, 0.0];
        assert!((0..replay.len()).all(|row| stands(row) || poacher_row_is_scripted(replay, row)));
        let idle = (0..replay.len()).filter(|&row| stands(row)).count();
        let share = idle as f64 / replay.len() as f64;
        assert!(
            (0.25..0.75).contains(&share),
            "{idle} of {} idle",
            replay.len()
        );

        let simple = Trainer::new(small(GameName::Simple, RewardChoice::Original)).unwrap();
        let simple_file = dir.join("simple.safetensors");
        crate::policy_file::write_policy_file(
            &simple_file,
            GameName::Simple,
            &[simple.learner().policy(0).unwrap().clone()],
        )
        .unwrap();
        let refused = |entry: &Path| {
            Trainer::new(TrainParams {
                opponent_pool: vec![entry.display().to_string()],
                ..p.clone()
            })
            .err()
            .unwrap()
            .to_string()
        };
        let e = refused(&simple_file);
        assert!(
            e.contains("opponent_pool") && e.contains("trained on this game"),
            "{e}"
        );
        // A run in which the poacher played its script: its poacher actor never trained.
        let scripted_run = dir.join("scripted-run");
        std::fs::create_dir_all(&scripted_run).unwrap();
        let mut s = Trainer::new(p.clone()).unwrap();
        s.run(&mut ()).unwrap();
        crate::run::write_params(&scripted_run, &p).unwrap();
        let actors: Vec<_> = (0..3)
            .map(|i| s.learner().policy(i).unwrap().clone())
            .collect();
        crate::policy_file::write_policy_file(
            &scripted_run.join("policy.safetensors"),
            game,
            &actors,
        )
        .unwrap();
        let e = refused(&scripted_run);
        assert!(e.contains("agent 0 played its script"), "{e}");
        let e = refused(&dir.join("missing"));
        assert!(e.contains("opponent_pool") && e.contains("missing"), "{e}");
        let e = TrainParams {
            adv_policy: Algorithm::Maddpg,
            ..p
        }
        .validate()
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("opponent_pool") && e.contains("neither team"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Whether the poacher's stored action of `row` is what its script plays at the row's
    /// observation (own position, velocity and the animals, which are all the script reads).
    fn poacher_row_is_scripted(replay: &maddpg_nn::replay::ReplayBuffer, row: usize) -> bool {
        let o = replay.get(row, Field::Obs(0)).unwrap();
        let v = |k: usize| Vec2::new(f64::from(o[k]), f64::from(o[k + 1]));
        let (pos, vel) = (v(0), v(2));
        let animals: Vec<Vec2> = (0..8).map(|k| pos + v(18 + 2 * k)).collect();
        let far = (Vec2::new(5.0, 5.0), Vec2::new(0.0, 0.0));
        let seen = GameName::RangerPoacherUav
            .observation_at(&[(pos, vel), far, far], &animals, AgentId(0))
            .unwrap();
        let u = maddpg_world::policy::ScriptedPoacher.act(&seen);
        let stored = replay.get(row, Field::Act(0)).unwrap();
        (f64::from(stored[0]) - u.0.x).abs() < 1e-3 && (f64::from(stored[1]) - u.0.y).abs() < 1e-3
    }

    #[test]
    fn a_demonstrating_poacher_plays_its_script_in_its_share_of_episodes_and_still_learns() {
        let demo = |rate: f64| {
            let mut p = small(GameName::RangerPoacherUav, RewardChoice::Original);
            p.adv_demo_rate = rate;
            let mut t = Trainer::new(p).unwrap();
            let actor = t.learner().network(0, NetKind::Actor).unwrap().clone();
            t.run(&mut ()).unwrap();
            assert!(t.learner().warmed_up(), "updates ran");
            assert_ne!(
                t.learner().network(0, NetKind::Actor).unwrap(),
                &actor,
                "it learns"
            );
            let replay = t.learner().replay();
            let scripted = (0..replay.len())
                .filter(|&row| poacher_row_is_scripted(replay, row))
                .count();
            (scripted, replay.len())
        };
        let (all, rows) = demo(1.0);
        assert_eq!(all, rows, "every step of every episode is the script's");
        let (none, rows) = demo(0.0);
        assert!(
            none < rows / 10,
            "{none} of {rows} rows look scripted without demonstrations"
        );
        let (some, rows) = demo(0.5);
        assert!(
            rows / 5 < some && some < rows * 4 / 5,
            "{some} of {rows} rows scripted at rate 0.5"
        );
        let mut scripted = small(GameName::RangerPoacherUav, RewardChoice::Original);
        scripted.adv_policy = Algorithm::Scripted;
        scripted.adv_demo_rate = 0.5;
        let e = scripted.validate().unwrap_err().to_string();
        assert!(e.contains("adv_demo_rate"), "{e}");
    }
}
