//! `maddpg`: the one command-line program. Subcommands only; the work is in the crates.

mod graph_cmd;
mod reproduce_cmd;

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressFinish, ProgressStyle};
use maddpg_learn::curve::Block;
use maddpg_learn::eval::{EvalSpec, PolicySource, baseline_matchups, crossplay, evaluate};
use maddpg_learn::policy_file::read_policy_file;
use maddpg_learn::reproduce::reference::{
    self, ORIGINAL_CURVES_SOURCE, original_curve, original_provenance,
};
use maddpg_learn::reproduce::{ExperimentId, Plan};
use maddpg_learn::settings::TrainParams;
use maddpg_learn::train::TrainObserver;
use maddpg_learn::{Maddpg, run, settings, speed, study};
use maddpg_world::EpisodeOutcome;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use maddpg_world::play::record_gif;
use maddpg_world::policy::{BuiltinPolicy, Policy};
use maddpg_world::render::{Camera, DEFAULT_FRAME_DELAY_CS};
use maddpg_world::{AgentId, Ending, Env, GameName};

#[derive(Parser)]
#[command(
    name = "maddpg",
    version,
    about = "MADDPG for the particle-world games: train, evaluate, render"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train MADDPG in process (game and learner in one loop) and write a run folder.
    Train(TrainArgs),
    /// Play episodes with trained or built-in teams: outcome rates and returns with 95% intervals.
    Eval(EvalArgs),
    /// Play episodes with built-in policies and write them as an animated GIF.
    Render(RenderArgs),
    /// The learning benchmark: both games over several seeds, curves, times, and
    /// ranger_poacher_uav against the scripted baselines.
    Benchmark(BenchmarkArgs),
    /// The whole assignment: every experiment over several seeds, plots, GIFs and report.md.
    Reproduce(reproduce_cmd::ReproduceArgs),
    /// One agent's deterministic control for one observation, from a policy file (JSON).
    Act(ActArgs),
    /// Train (or deploy) through the ROS 2 graph: trainer, simulator and one policy node per
    /// agent as separate processes on the local DDS domain, from a preset in params/.
    Launch(graph_cmd::LaunchArgs),
    /// Run one ROS 2 node (simulator, policy or trainer), e.g. from your own launch file.
    Node(graph_cmd::NodeArgs),
}

#[derive(Args)]
struct ActArgs {
    /// Run folder or policy.safetensors.
    #[arg(long)]
    policy: PathBuf,
    /// Agent name (poacher, ranger, uav; agent_0 in simple, as its ROS namespace) or id.
    #[arg(long)]
    agent: String,
    /// The network input, comma-separated (34 values for ranger_poacher_uav, 4 for simple).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    obs: Vec<f32>,
}

fn act(args: &ActArgs) -> Result<()> {
    let set = read_policy_file(&args.policy)?;
    let u = set.control(&args.agent, &args.obs)?;
    println!("{}", serde_json::json!({ "control": u }));
    Ok(())
}

#[derive(Args)]
struct BenchmarkArgs {
    /// Seeds, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [0u64, 1, 2])]
    seeds: Vec<u64>,
    /// Games, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [GameName::Simple, GameName::RangerPoacherUav])]
    games: Vec<GameName>,
    /// Folder for the runs.
    #[arg(long, default_value = "runs/benchmark")]
    out: PathBuf,
    /// Episodes per evaluation of each matchup [default: 1000; with --quick 40].
    #[arg(long)]
    eval_episodes: Option<usize>,
    /// Short smoke-test variant (seconds): the tiny runs of `reproduce --quick` and short
    /// timings. Its figures show the output's shape, not the program's speed.
    #[arg(long)]
    quick: bool,
    /// No progress bar, only a line per block (also when standard output is not a terminal).
    #[arg(long)]
    quiet: bool,
}

fn fmt_agents(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|a| format!("{a:.3}")).collect();
    format!("[{}]", parts.join(", "))
}

/// The training parameters `benchmark` runs for `game`: the original's, or with `--quick`
/// those of `reproduce --quick` (one definition of the tiny runs).
fn benchmark_params(game: GameName, quick: bool) -> TrainParams {
    let id = match game {
        GameName::Simple => ExperimentId::Simple,
        GameName::RangerPoacherUav => ExperimentId::Rpu,
    };
    let plan = if quick { Plan::quick() } else { Plan::full() };
    plan.experiment(id)
        .map_or_else(|| TrainParams::for_game(game), |e| e.params.clone())
}

fn benchmark(args: &BenchmarkArgs) -> Result<()> {
    let effort = if args.quick {
        speed::Effort::QUICK
    } else {
        speed::Effort::FULL
    };
    let eval_episodes = args
        .eval_episodes
        .unwrap_or(if args.quick { 40 } else { 1000 });
    if eval_episodes == 0 {
        anyhow::bail!("--eval-episodes must be at least 1, got 0");
    }
    // A bar on a terminal only: redirected output keeps the block lines and no bar.
    let quiet = args.quiet || !std::io::stdout().is_terminal();
    println!("this machine: {}", speed::machine());
    if args.quick {
        println!(
            "--quick: tiny runs and short timings; the figures show the output, not the speed"
        );
    }
    for &game in &args.games {
        let params = benchmark_params(game, args.quick);
        println!(
            "== {game}: {} episodes of at most {} steps, blocks of {}, batch {}, seeds {:?} ==",
            params.episodes,
            params.max_episode_len,
            params.save_rate,
            params.batch_size,
            args.seeds
        );
        let mut runs = Vec::with_capacity(args.seeds.len());
        // One seed per call, so each seed's line comes as soon as it finishes.
        for &seed in &args.seeds {
            let mut observer = |s: u64| -> Box<dyn TrainObserver> {
                let mut p = Progress::new(params.episodes, 0, game, quiet)
                    .labelled(format!("{game} seed {s}"));
                // The trainer drops it at the end of the run: that takes the bar off the screen.
                p.bar = p.bar.clone().with_finish(ProgressFinish::AndClear);
                Box::new(p)
            };
            let done =
                study::train_seeds(&params, game.as_str(), &[seed], &args.out, &mut observer)?;
            for r in &done {
                let m = &r.summary;
                println!(
                    "seed {}: {} episodes, {} steps in {:.2} s: {:.0} episodes/s, {:.0} steps/s",
                    r.seed,
                    m.episodes,
                    m.train_step,
                    m.seconds,
                    m.episodes as f64 / m.seconds,
                    m.train_step as f64 / m.seconds
                );
                let blocks: Vec<String> = r.blocks.iter().map(|b| fmt_agents(&b.agents)).collect();
                println!("        blocks {}", blocks.join(" "));
                if let Some(b) = r.blocks.last() {
                    println!("        final block {}", fmt_agents(&b.agents));
                }
            }
            runs.extend(done);
        }
        let secs: Vec<f64> = runs.iter().map(|r| r.summary.seconds).collect();
        let total: f64 = secs.iter().sum();
        let per_run = total / runs.len().max(1) as f64;
        println!(
            "wall time: {total:.2} s for {} seeds ({per_run:.2} s per run)",
            runs.len()
        );

        let config = params.learner_config();
        let round = speed::RoundSpeed::measure(game.obs_dims(), &config, effort)?;
        let two = round.two_threads.map_or(String::new(), |t| {
            format!("{:.3} ms on 2 threads, ", t * 1e3)
        });
        let load = speed::load_average()
            .map(|l| format!(", load average {l}"))
            .unwrap_or_default();
        println!(
            "update round (batch {}, measured now{load}): {two}{:.3} ms on 1 thread; sgemm floor of its {} products {:.3} ms on 1 thread ({:.1} GFLOP/s; all products {:.3} ms); round / floor {} on 1 thread",
            config.batch_size,
            round.one_thread * 1e3,
            round.floor.products.len(),
            round.floor.sgemm_seconds() * 1e3,
            round.floor.sgemm_gflops(),
            round.floor.all_seconds() * 1e3,
            round.over_floor().map_or("-".into(), |r| format!("{r:.2}"))
        );

        let original = original_curve(game).map_err(|e| {
            anyhow::anyhow!(
                "{ORIGINAL_CURVES_SOURCE} (built into the program): {e}; rebuild from an intact checkout"
            )
        })?;
        println!(
            "original code ({ORIGINAL_CURVES_SOURCE}: {}):",
            original_provenance()
        );
        let blocks: Vec<String> = original.iter().map(|b| fmt_agents(&b.agents)).collect();
        println!(
            "        blocks {}; {} episodes in {:.1} s (the sum of its blocks' seconds)",
            blocks.join(" "),
            reference::total_episodes(&original),
            reference::total_seconds(&original)
        );
        if let Some(x) = reference::original_over_ours(&original, per_run, params.episodes) {
            println!(
                "original / ours, per episode: {x:.1}x ({:.1} s for {} episodes against {per_run:.2} s for {}; measured on different occasions: it holds for this machine only if the original ran on it)",
                reference::total_seconds(&original),
                reference::total_episodes(&original),
                params.episodes
            );
        }

        if game == GameName::RangerPoacherUav {
            for r in &runs {
                println!(
                    "seed {} against the baselines ({eval_episodes} deterministic episodes each):",
                    r.seed
                );
                let rows = crossplay(
                    &baseline_matchups(r.dir()),
                    eval_episodes,
                    777,
                    params.max_episode_len,
                )?;
                for (m, rep) in rows {
                    println!(
                        "  {:<34} caught {:.3}  captured {:.3}  time-out {:.3}",
                        m.label, rep.caught.mean, rep.captured.mean, rep.timeout.mean
                    );
                }
            }
        }
    }
    Ok(())
}

#[derive(Args)]
struct EvalArgs {
    /// Game (default: the game of --run, else ranger_poacher_uav).
    #[arg(long)]
    scenario: Option<GameName>,
    /// Run folder or policy file whose policies play every agent not named below.
    #[arg(long)]
    run: Option<PolicySource>,
    /// Poacher: scripted, random, idle, or a run folder / policy file.
    #[arg(long)]
    poacher: Option<PolicySource>,
    /// Ranger and UAV together (the team), like --ranger X --uav X.
    #[arg(long)]
    rangers: Option<PolicySource>,
    /// Ranger alone.
    #[arg(long)]
    ranger: Option<PolicySource>,
    /// UAV alone.
    #[arg(long)]
    uav: Option<PolicySource>,
    /// Episodes to play.
    #[arg(long, default_value_t = 1000)]
    episodes: usize,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 12345)]
    seed: u64,
    /// Time limit (default 50 for ranger_poacher_uav, 25 for simple).
    #[arg(long)]
    max_episode_len: Option<u32>,
    /// Sample actions with exploration noise, as in training.
    #[arg(long)]
    explore: bool,
    /// Also write the first episodes as a GIF here.
    #[arg(long)]
    gif: Option<PathBuf>,
    /// Episodes in the GIF.
    #[arg(long, default_value_t = 5)]
    gif_episodes: usize,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

fn eval(args: &EvalArgs) -> Result<()> {
    let scenario = match (args.scenario, &args.run) {
        (Some(g), _) => g,
        (None, Some(PolicySource::Run(p))) => read_policy_file(p)?.scenario,
        (None, _) => GameName::RangerPoacherUav,
    };
    let fallback = args
        .run
        .clone()
        .unwrap_or(PolicySource::Builtin(BuiltinPolicy::Scripted));
    let pick = |x: &Option<PolicySource>| x.clone().unwrap_or_else(|| fallback.clone());
    let sources = match scenario {
        GameName::Simple => vec![fallback.clone()],
        GameName::RangerPoacherUav => vec![
            pick(&args.poacher),
            pick(&args.ranger.clone().or(args.rangers.clone())),
            pick(&args.uav.clone().or(args.rangers.clone())),
        ],
    };
    let spec = EvalSpec {
        scenario,
        sources: sources.clone(),
        episodes: args.episodes,
        seed: args.seed,
        max_episode_len: args
            .max_episode_len
            .unwrap_or(TrainParams::for_game(scenario).max_episode_len),
        explore: args.explore,
        gif: args.gif.clone(),
        gif_episodes: args.gif_episodes,
    };
    let report = evaluate(&spec)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let names = run::agent_names(scenario);
    for (n, s) in names.iter().zip(&sources) {
        println!("{n:>8}: {s}");
    }
    println!(
        "{} episodes of {scenario} (seed {}, {}), mean length {:.1} steps; 95% intervals in brackets",
        report.episodes,
        args.seed,
        if args.explore {
            "exploring"
        } else {
            "deterministic"
        },
        report.mean_steps
    );
    if scenario == GameName::RangerPoacherUav {
        println!("  poacher caught   {}", report.caught);
        println!("  animal captured  {}", report.captured);
        println!("  time-out         {}", report.timeout);
    }
    for (n, r) in names.iter().zip(&report.returns) {
        println!("  return {n:<9} {r}");
    }
    if let Some(d) = report.final_distance {
        println!("  final distance   {d}");
    }
    if let Some(g) = &args.gif {
        println!("wrote {}", g.display());
    }
    Ok(())
}

#[derive(Args)]
struct TrainArgs {
    /// ROS 2 parameter file for the trainer node (`trainer: ros__parameters: ...`), e.g. params/trainer.yaml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Game: simple or ranger_poacher_uav (default ranger_poacher_uav).
    #[arg(long)]
    scenario: Option<GameName>,
    /// Episodes to train.
    #[arg(long)]
    episodes: Option<u64>,
    /// Time limit of an episode in steps.
    #[arg(long)]
    max_episode_len: Option<u32>,
    /// Episodes per learning-curve block and checkpoint.
    #[arg(long)]
    save_rate: Option<usize>,
    /// Seed of resets and learner.
    #[arg(long)]
    seed: Option<u64>,
    /// Adam learning rate.
    #[arg(long)]
    lr: Option<f32>,
    /// Discount factor.
    #[arg(long)]
    gamma: Option<f32>,
    /// Mini-batch size.
    #[arg(long)]
    batch_size: Option<usize>,
    /// Soft target update rate.
    #[arg(long)]
    tau: Option<f32>,
    /// Units in each of the two hidden layers.
    #[arg(long)]
    num_units: Option<usize>,
    /// Agents (from id 0) in the adversary team.
    #[arg(long)]
    num_adversaries: Option<usize>,
    /// maddpg or ddpg for the good team.
    #[arg(long)]
    good_policy: Option<String>,
    /// maddpg or ddpg for the adversaries.
    #[arg(long)]
    adv_policy: Option<String>,
    /// Reward to train on: original or shaped.
    #[arg(long)]
    reward: Option<String>,
    /// Any parameter by name, as name=value (repeatable); `maddpg train --list-params` lists them.
    #[arg(short = 'p', long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Print every parameter with the value this command would use (ROS 2 YAML) and exit.
    #[arg(long)]
    list_params: bool,
    /// Run folder (default: a new folder under ./runs).
    #[arg(long, visible_alias = "run-dir")]
    out: Option<PathBuf>,
    /// Continue the run in this folder from its checkpoint.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// No progress bar (block lines only).
    #[arg(long)]
    quiet: bool,
}

impl TrainArgs {
    /// The named flags and `-p` pairs as parameter overrides.
    fn overrides(&self) -> Result<BTreeMap<String, serde_json::Value>> {
        use serde_json::json;
        let mut o = BTreeMap::new();
        let mut put = |k: &str, v: Option<serde_json::Value>| {
            if let Some(v) = v {
                o.insert(k.to_string(), v);
            }
        };
        put("scenario", self.scenario.map(|v| json!(v.as_str())));
        put("episodes", self.episodes.map(|v| json!(v)));
        put("max_episode_len", self.max_episode_len.map(|v| json!(v)));
        put("save_rate", self.save_rate.map(|v| json!(v)));
        put("seed", self.seed.map(|v| json!(v)));
        put("lr", self.lr.map(|v| json!(v)));
        put("gamma", self.gamma.map(|v| json!(v)));
        put("batch_size", self.batch_size.map(|v| json!(v)));
        put("tau", self.tau.map(|v| json!(v)));
        put("hidden", self.num_units.map(|v| json!([v, v])));
        put("num_adversaries", self.num_adversaries.map(|v| json!(v)));
        put("good_policy", self.good_policy.as_ref().map(|v| json!(v)));
        put("adv_policy", self.adv_policy.as_ref().map(|v| json!(v)));
        put("reward", self.reward.as_ref().map(|v| json!(v)));
        for p in &self.params {
            let (k, v) = settings::parse_override(p)?;
            o.insert(k, v);
        }
        Ok(o)
    }
}

/// Shows training progress: a bar with episodes/s, ETA and recent rewards, and a line per
/// block with its rewards and, in ranger_poacher_uav, how its episodes ended.
struct Progress {
    bar: ProgressBar,
    game: GameName,
    names: &'static [&'static str],
    recent: Vec<Vec<f64>>,
    /// Episodes of the open block that ended caught, captured, by time-out.
    outcomes: [u64; 3],
    /// Put before each block line (several runs share one output).
    label: String,
    start: Instant,
}

impl Progress {
    fn new(total: u64, done: u64, game: GameName, quiet: bool) -> Self {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(total)
        };
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:30} {pos}/{len} episodes  {per_sec}  ETA {eta}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_position(done);
        let names = run::agent_names(game);
        Self {
            bar,
            game,
            names,
            recent: vec![Vec::new(); names.len()],
            outcomes: [0; 3],
            label: String::new(),
            start: Instant::now(),
        }
    }

    /// The same, with `label` before each block line.
    fn labelled(mut self, label: String) -> Self {
        self.label = label;
        self
    }
}

impl TrainObserver for Progress {
    fn episode(&mut self, outcome: &EpisodeOutcome, _train_step: u64) {
        self.bar.inc(1);
        let k = match outcome.ending {
            Ending::PoacherCaught { .. } => 0,
            Ending::AnimalCaptured { .. } => 1,
            Ending::TimeOut { .. } => 2,
        };
        self.outcomes[k] += 1;
        for (r, v) in self.recent.iter_mut().zip(&outcome.returns) {
            r.push(*v);
            if r.len() > 100 {
                r.remove(0);
            }
        }
        if outcome.episode.is_multiple_of(20) {
            let parts: Vec<String> = self
                .names
                .iter()
                .zip(&self.recent)
                .map(|(n, r)| format!("{n} {:.3}", r.iter().sum::<f64>() / r.len().max(1) as f64))
                .collect();
            self.bar
                .set_message(format!("last 100: {}", parts.join(", ")));
        }
    }

    fn block(&mut self, block: &Block, _learner: &Maddpg) {
        let agents: Vec<String> = block.agents.iter().map(|a| format!("{a:.3}")).collect();
        // simple has no catch or capture: every episode ends by the time limit.
        let outcomes = match self.game {
            GameName::RangerPoacherUav => {
                let [c, a, t] = self.outcomes;
                format!(", episodes caught {c}, captured {a}, time-out {t}")
            }
            GameName::Simple => String::new(),
        };
        self.outcomes = [0; 3];
        let label = if self.label.is_empty() {
            String::new()
        } else {
            format!("{}: ", self.label)
        };
        let line = format!(
            "{label}steps: {}, episodes: {}, mean episode reward: {:.3}, agent episode reward: [{}]{outcomes}, time: {:.1} s ({:.1} s total)",
            block.train_step,
            block.episode,
            block.total,
            agents.join(", "),
            block.seconds,
            self.start.elapsed().as_secs_f64()
        );
        if self.bar.is_hidden() {
            println!("{line}");
        } else {
            self.bar.println(line);
        }
    }
}

fn train(args: &TrainArgs) -> Result<()> {
    let overrides = args.overrides()?;
    if args.list_params {
        let params = settings::resolve(args.config.as_deref(), run::TRAINER_NODE, &overrides)?;
        print!("{}", run::params_yaml(&params)?);
        return Ok(());
    }
    let (params, dir, resume) = match &args.resume {
        Some(dir) => {
            let ck = run::resume_checkpoint(dir)?;
            let params = match &ck {
                Some(ck) => ck.params.clone(),
                None => {
                    println!(
                        "{} has no checkpoint yet (stopped before its first block): starting it again from its params.yaml",
                        dir.display()
                    );
                    settings::resolve(
                        Some(&dir.join("params.yaml")),
                        run::TRAINER_NODE,
                        &Default::default(),
                    )?
                }
            };
            let from_file = match &args.config {
                Some(file) => settings::read_ros_params(file, run::TRAINER_NODE)?,
                None => Default::default(),
            };
            let file_name = args.config.as_ref().map(|f| f.display().to_string());
            let params = settings::layered(
                params,
                &[
                    (file_name.as_deref().unwrap_or_default(), &from_file),
                    ("command line", &overrides),
                ],
            )?;
            (params, dir.clone(), ck)
        }
        None => {
            let params = settings::resolve(args.config.as_deref(), run::TRAINER_NODE, &overrides)?;
            let dir = match &args.out {
                Some(d) => {
                    run::ensure_run_dir(d)?;
                    d.clone()
                }
                None => run::new_run_dir(Path::new("runs"), params.scenario.as_str())?,
            };
            (params, dir, None)
        }
    };
    let done = resume.as_ref().map_or(0, |c| c.log.episodes_done());
    println!(
        "training {} for {} episodes (seed {}, reward {}) into {}",
        params.scenario,
        params.episodes,
        params.seed,
        params.reward,
        dir.display()
    );
    let mut progress = Progress::new(params.episodes, done, params.scenario, args.quiet);
    let summary = run::execute(&params, &dir, resume, &mut progress)?;
    progress.bar.finish_and_clear();
    println!(
        "finished {} episodes ({} steps) in {:.2} s; run folder {}",
        summary.episodes,
        summary.train_step,
        summary.seconds,
        summary.dir.display()
    );
    if let Some(b) = &summary.last_block {
        let agents: Vec<String> = b.agents.iter().map(|a| format!("{a:.3}")).collect();
        println!(
            "final block (episodes to {}): [{}]",
            b.episode,
            agents.join(", ")
        );
    }
    Ok(())
}

/// Which policy drives each agent.
#[derive(Args)]
struct Roster {
    /// Policy for every agent not named below: scripted, random or idle.
    #[arg(long, default_value = "scripted")]
    policy: BuiltinPolicy,
    /// Policy of the poacher (ranger_poacher_uav).
    #[arg(long)]
    poacher: Option<BuiltinPolicy>,
    /// Policy of the ranger (ranger_poacher_uav).
    #[arg(long)]
    ranger: Option<BuiltinPolicy>,
    /// Policy of the UAV (ranger_poacher_uav).
    #[arg(long)]
    uav: Option<BuiltinPolicy>,
}

impl Roster {
    fn policies(&self, game: GameName, seed: u64) -> Vec<Box<dyn Policy>> {
        let roles = match game {
            GameName::RangerPoacherUav => vec![self.poacher, self.ranger, self.uav],
            GameName::Simple => vec![None],
        };
        roles
            .into_iter()
            .enumerate()
            .map(|(i, p)| {
                p.unwrap_or(self.policy)
                    .build(game, AgentId(i), seed.wrapping_add(1 + i as u64))
            })
            .collect()
    }
}

#[derive(Args)]
struct RenderArgs {
    /// Game to play: simple or ranger_poacher_uav.
    #[arg(long, default_value = "ranger_poacher_uav")]
    scenario: GameName,
    #[command(flatten)]
    roster: Roster,
    /// Number of episodes in the GIF.
    #[arg(long, default_value_t = 3)]
    episodes: usize,
    /// Seed of the episodes' starting positions (and of random policies).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Time limit of an episode in steps (default: the game's, 25 for simple, 50 for
    /// ranger_poacher_uav).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    max_episode_len: Option<u32>,
    /// Image side in pixels.
    #[arg(long, default_value_t = 700)]
    size: u32,
    /// Delay between frames in hundredths of a second.
    #[arg(long, default_value_t = DEFAULT_FRAME_DELAY_CS)]
    frame_delay: u16,
    /// Where to write the GIF.
    #[arg(long, default_value = "episode.gif")]
    out: PathBuf,
}

fn render(args: &RenderArgs) -> Result<()> {
    // The game's own time limit unless asked otherwise, as train and eval use.
    let limit = args
        .max_episode_len
        .unwrap_or(TrainParams::for_game(args.scenario).max_episode_len);
    let mut env = Env::new(args.scenario, args.seed, limit);
    let mut policies = args.roster.policies(args.scenario, args.seed);
    let camera = Camera {
        width: args.size,
        height: args.size,
        ..Camera::default()
    };
    let outcomes = record_gif(
        &mut env,
        &mut policies,
        args.episodes,
        &args.out,
        camera,
        args.frame_delay,
    )
    .with_context(|| format!("rendering {} episodes", args.episodes))?;
    for o in &outcomes {
        let how = match o.ending {
            Ending::PoacherCaught { step } => format!("poacher caught at step {step}"),
            Ending::AnimalCaptured { animal, step } => {
                format!("animal {animal} captured at step {step}")
            }
            Ending::TimeOut { steps } => format!("time-out after {steps} steps"),
        };
        let returns: Vec<String> = o.returns.iter().map(|r| format!("{r:.3}")).collect();
        let distance = o
            .final_distance
            .map(|d| format!(", final distance {d:.3}"))
            .unwrap_or_default();
        println!(
            "episode {}: {how}; returns [{}]{distance}",
            o.episode,
            returns.join(", ")
        );
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// The error and its causes, leaving out a cause whose text the message before it already holds.
fn error_chain(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if !text.contains(&part) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&part);
        }
    }
    text
}

fn main() -> ExitCode {
    // A reader that goes away (`maddpg train | head -1`) ends the program as it ends any
    // Unix tool, instead of a panic in println!: Rust ignores SIGPIPE unless told not to.
    // SAFETY: setting a signal's disposition to its default, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(args) => render(args),
        Command::Train(args) => train(args),
        Command::Eval(args) => eval(args),
        Command::Benchmark(args) => benchmark(args),
        Command::Reproduce(args) => reproduce_cmd::run(args),
        Command::Act(args) => act(args),
        Command::Launch(args) => graph_cmd::launch(args),
        Command::Node(args) => graph_cmd::node(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::from(2)
        }
    }
}
