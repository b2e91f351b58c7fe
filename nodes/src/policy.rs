//! The policy node of one agent: its observation in, `cmd_vel` out, with the actor's
//! weights from the trainer's latched topic or from a finished run's policy file. The
//! network input is the world crate's encoder; the actor is the learner's.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use maddpg_learn::policy_file::read_policy_file;
use maddpg_learn::{MatRef, Policy};
use maddpg_msgs::geometry_msgs::{Twist, TwistStamped, Vector3};
use maddpg_msgs::std_msgs::Header;
use maddpg_msgs::{AgentObservation, AgentObservationBatch, CommandBatch, PolicyWeights};
use maddpg_params::Params;
use maddpg_world::{Control, GameName, Vec2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::dds::{NodeError, RosNode, Subscription, Waiter, Writer, qos};
use crate::diagnostics::{Diagnostics, Health, Since};
use crate::standard_inputs::StandardInputs;
use crate::{NodeStartup, ParamTable};

maddpg_params::params! {
    /// The policy node's parameters.
    #[derive(Clone, Debug, PartialEq)]
    pub struct PolicyParams {
        /// The game
        #[param(read_only)]
        scenario: GameName = GameName::DEFAULT,
        /// The agent this node drives (poacher, ranger, uav; agent_0 in simple); empty: the last part of the namespace
        #[param(read_only)]
        agent: String = String::new(),
        /// Sample exploratory actions (training); false: the deterministic action (deployment)
        explore: bool = true,
        /// A finished run's policy.safetensors (or its folder); empty: weights from /<agent>/policy_weights
        #[param(read_only)]
        weights_file: String = String::new(),
        /// Seed of the exploration noise (each agent adds its id)
        #[param(range(0, i64::MAX), read_only)]
        seed: u64 = 0,
        /// Exploration noise of a tanh actor head
        #[param(range(0.0, 10.0), read_only)]
        tanh_noise_std: f64 = 0.1,
        /// What the observation is built from: observation (maddpg_msgs/AgentObservation on <agent>/observation, answered one by one), observation_batch (maddpg_msgs/AgentObservationBatch on <agent>/observation_batch, every world of a simulator with worlds > 1 at once, answered with one CommandBatch on <agent>/command_batch) or odometry (the standard messages a stack already has: every agent's nav_msgs/Odometry and the animals' geometry_msgs/PoseArray, answered at `rate` with the newest own odometry's stamp)
        #[param(choices("observation", "observation_batch", "odometry"), read_only)]
        inputs: String = "observation".into(),
        /// With inputs odometry: each agent's nav_msgs/Odometry topic, in id order; empty: <agent>/odom beside this agent's topics (as the simulator publishes them)
        #[param(read_only)]
        odom_topics: Vec<String> = Vec::new(),
        /// With inputs odometry: the animals' geometry_msgs/PoseArray topic (simple: its landmark); empty: world/animals beside the agents' topics (as the simulator publishes it)
        #[param(read_only)]
        animals_topic: String = String::new(),
        /// With inputs odometry: answers per second
        #[param(range(0.1, 1000.0))]
        rate: f64 = 10.0,
    }
}

/// The policy node's parameters.
pub fn params() -> ParamTable {
    let mut t = ParamTable::new();
    // A fixed declaration with distinct names: always declarable.
    t.declare_specs(&PolicyParams::specs(()))
        .expect("policy parameters are well-formed");
    t
}

fn bad(name: &str, message: String) -> NodeError {
    NodeError::Param {
        name: name.into(),
        message,
    }
}

/// Which agent of `game` the node drives.
fn agent_of(given: &str, namespace: &str, game: GameName) -> Result<(usize, String), NodeError> {
    let wanted = if given.is_empty() {
        namespace.rsplit('/').next().unwrap_or_default().to_string()
    } else {
        given.to_string()
    };
    // The graph's name (the namespace, `agent_0`) or the messages' (`agent 0`).
    let spec = game.spec();
    (0..spec.n_agents())
        .position(|i| spec.agent_names[i] == wanted || spec.original_names[i] == wanted)
        .map(|i| (i, spec.original_names[i].to_string()))
        .ok_or_else(|| {
            bad(
                "agent",
                format!(
                    "'{wanted}' is not an agent of {game}; agents: {} (set -p agent:=... or -r __ns:=/<agent>)",
                    spec.agent_names.join(", ")
                ),
            )
        })
}

/// Counters of one policy run.
#[derive(Debug, Default, Clone, Copy)]
pub struct PolicyStats {
    /// Commands published.
    pub commands: u64,
    /// Weight messages taken.
    pub weights: u64,
    /// Messages refused (wrong agent, sizes, values).
    pub rejected: u64,
    /// Commands sent again for an observation sent again (the first was lost).
    pub repeated: u64,
}

/// The network input of an observation message for agent `agent`, written into `input`
/// (its length is the agent's observation size): refused, with the reason, when the
/// message is another agent's, does not fit the game, has another size, or holds a value that is not finite as f64 or as the f32
/// the network takes (1e300 is a finite f64 but an infinite f32).
pub fn network_input(
    obs: &AgentObservation,
    agent: usize,
    input: &mut [f32],
) -> Result<(), String> {
    if usize::from(obs.agent_id) != agent {
        return Err(format!(
            "an observation of agent {}; this node drives agent {agent}",
            obs.agent_id
        ));
    }
    let v = obs.encode().map_err(|e| e.to_string())?;
    fill_input(&v, input)
}

/// Writes the network input `v` into `input` as f32: refused when its length differs or
/// a value is not finite as the f32 the network takes.
pub fn fill_input(v: &[f64], input: &mut [f32]) -> Result<(), String> {
    if v.len() != input.len() {
        return Err(format!(
            "an observation of {} values; the agent needs {}",
            v.len(),
            input.len()
        ));
    }
    for (d, s) in input.iter_mut().zip(v) {
        *d = *s as f32;
    }
    match input.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(format!(
            "network input {i} is {}, beyond what an f32 holds",
            v[i]
        )),
        None => Ok(()),
    }
}

/// Whether weights are this node's: agent `agent`, whose network takes `obs_dim` inputs.
/// Their own soundness (sizes, values) is [`crate::weights::policy_from_message`]'s check.
fn weights_fit(w: &PolicyWeights, agent: usize, obs_dim: usize) -> Result<(), String> {
    if usize::from(w.agent_id) != agent || w.layer_sizes.first() != Some(&(obs_dim as u32)) {
        return Err(format!(
            "weights for agent {} with layer sizes {:?}, not for agent {agent} (input {obs_dim})",
            w.agent_id, w.layer_sizes
        ));
    }
    Ok(())
}

/// The `cmd_vel` velocity of `policy`'s action for the network `input`: `u` times the
/// agent's `command_speed`, m/s in the world frame.
fn velocity_for(
    policy: &mut Policy,
    input: &[f32],
    explore: bool,
    rng: &mut ChaCha8Rng,
    command_speed: f64,
) -> Result<Vector3, String> {
    let u = policy
        .act(input, explore, rng)
        .map_err(|e| e.to_string())?
        .control();
    Ok(velocity_of(u, command_speed))
}

/// The velocity, m/s in the world frame, that control `u` drives an agent of
/// `command_speed` at.
fn velocity_of(u: [f32; 2], command_speed: f64) -> Vector3 {
    let v = Control(Vec2::new(f64::from(u[0]), f64::from(u[1]))).to_velocity(command_speed);
    Vector3::planar(v.x, v.y)
}

/// The commands answering an observation batch for agent `agent` (network input
/// `obs_dim`): one velocity per world, in the batch's world order; refused, with the
/// reason, when the batch is another agent's, its sizes disagree or a value is not finite.
fn answer_batch(
    batch: &AgentObservationBatch,
    agent: usize,
    obs_dim: usize,
    policy: &Policy,
    explore: bool,
    rng: &mut ChaCha8Rng,
    command_speed: f64,
) -> Result<CommandBatch, String> {
    if usize::from(batch.agent_id) != agent {
        return Err(format!(
            "an observation batch of agent {}; this node drives agent {agent}",
            batch.agent_id
        ));
    }
    let n = batch.worlds.len();
    if n == 0 {
        return Err("a batch of no worlds".into());
    }
    if batch.obs_dim as usize != obs_dim || batch.inputs.len() != n * obs_dim {
        return Err(format!(
            "a batch of {} inputs for {n} worlds of {} values; the agent needs {obs_dim} per world",
            batch.inputs.len(),
            batch.obs_dim
        ));
    }
    if let Some(i) = batch.inputs.iter().position(|x| !x.is_finite()) {
        return Err(format!("input {i} is {}", batch.inputs[i]));
    }
    let obs = MatRef::dense(&batch.inputs, obs_dim, n).map_err(|e| e.to_string())?;
    let actions = policy
        .act_batch(obs, explore, rng)
        .map_err(|e| e.to_string())?;
    let linear = actions
        .iter()
        .map(|a| velocity_of(a.control(), command_speed))
        .collect();
    Ok(CommandBatch {
        header: batch.header.clone(),
        agent_id: batch.agent_id,
        worlds: batch.worlds.clone(),
        linear,
    })
}

/// The `cmd_vel` answering the observation with `header`: velocity `linear` in the
/// observation's frame (the simulator's world frame), with its stamp.
fn command(header: &Header, linear: Vector3) -> TwistStamped {
    TwistStamped {
        header: header.clone(),
        twist: Twist {
            linear,
            angular: Vector3::default(),
        },
    }
}

/// What a policy node settles from its parameters before it opens DDS.
struct Setup {
    game: GameName,
    agent: usize,
    name: String,
    command_speed: f64,
    obs_dim: usize,
    noise: f32,
    /// The policy of `weights_file`, if one is given.
    policy: Option<Policy>,
    file: String,
}

/// Reads the game, the agent and the weights file of a node in `namespace`: every
/// refusal a policy node makes at start, before any DDS.
fn setup(p: &PolicyParams, namespace: &str) -> Result<Setup, NodeError> {
    let game = p.scenario;
    let (agent, name) = agent_of(&p.agent, namespace, game)?;
    let agents = game.agent_names();
    if p.inputs == "odometry" && !p.odom_topics.is_empty() && p.odom_topics.len() != agents.len() {
        return Err(bad(
            "odom_topics",
            format!(
                "{} topics for the {} agents of {game} ({}); give one per agent in that order, or none for <agent>/odom",
                p.odom_topics.len(),
                agents.len(),
                agents.join(", ")
            ),
        ));
    }
    let command_speed = game.build().world().command_speed(agent);
    let obs_dim = game.obs_dims()[agent];
    let noise = p.tanh_noise_std as f32;
    let mut policy: Option<Policy> = None;
    let file = p.weights_file.clone();
    if !file.is_empty() {
        // A run folder or its policy file: read_policy_file resolves which.
        let set =
            read_policy_file(Path::new(&file)).map_err(|e| bad("weights_file", e.to_string()))?;
        if set.scenario != game {
            return Err(bad(
                "weights_file",
                format!(
                    "{file} holds policies of {}, this node plays {game}",
                    set.scenario
                ),
            ));
        }
        policy = set.policies.into_iter().nth(agent);
    }
    Ok(Setup {
        game,
        agent,
        name,
        command_speed,
        obs_dim,
        noise,
        policy,
        file,
    })
}

/// Everything the node would refuse at start, without opening DDS (the launcher checks
/// every node this way before it starts any).
pub fn check(startup: &NodeStartup) -> Result<(), NodeError> {
    setup(
        &startup.params.read::<PolicyParams>()?,
        &startup.identity.namespace,
    )
    .map(|_| ())
}

/// Runs the policy node until `stop` is set.
pub fn run(node: RosNode, stop: &AtomicBool) -> Result<PolicyStats, NodeError> {
    let p = node.params().read::<PolicyParams>()?;
    let Setup {
        game,
        agent,
        name,
        command_speed,
        obs_dim,
        noise,
        mut policy,
        file,
    } = setup(&p, &node.startup().identity.namespace)?;
    let ns = game.agent_names()[agent].to_string();
    // In namespace `.../<agent>` the agent's topics are the namespace's; started elsewhere
    // with -p agent:=..., they are `<agent>/...` under the node's namespace.
    let in_own_namespace =
        node.startup().identity.namespace.rsplit('/').next() == Some(ns.as_str());
    let base = if in_own_namespace {
        String::new()
    } else {
        format!("{ns}/")
    };
    let mut waiter = Waiter::new()?;
    // Several worlds at once (a vectorized simulator's training): one message each way.
    let mut batches: Option<(Subscription<AgentObservationBatch>, Writer<CommandBatch>)> = None;
    let (mut observations, mut standard) = if p.inputs == "odometry" {
        // The simulator's namespace: where every agent's topics and world/animals are.
        let namespace = &node.startup().identity.namespace;
        let home = if in_own_namespace {
            namespace.rsplit_once('/').map_or("", |(parent, _)| parent)
        } else {
            namespace.trim_end_matches('/')
        };
        let topics: Vec<String> = if p.odom_topics.is_empty() {
            game.agent_names()
                .iter()
                .map(|a| format!("{home}/{a}/odom"))
                .collect()
        } else {
            p.odom_topics.clone()
        };
        let animals = match p.animals_topic.as_str() {
            "" => format!("{home}/world/animals"),
            t => t.to_string(),
        };
        let inputs = StandardInputs::open(&node, game, agent, &topics, &animals, &waiter, 2)?;
        (None, Some(inputs))
    } else if p.inputs == "observation_batch" {
        let mut sub =
            node.subscription(&format!("{base}observation_batch"), qos::best_effort(10))?;
        waiter.register(&mut sub, 0)?;
        let answers = node.writer(
            &node.resolve(&format!("{base}command_batch")),
            qos::reliable(10),
        )?;
        batches = Some((sub, answers));
        (None, None)
    } else {
        let mut sub: Subscription<AgentObservation> =
            node.subscription(&format!("{base}observation"), qos::best_effort(10))?;
        waiter.register(&mut sub, 0)?;
        (Some(sub), None)
    };
    // One trainer serves every stream: its weights are at the root, whatever the namespace.
    let mut weights: Subscription<PolicyWeights> =
        node.subscription(&format!("/{ns}/policy_weights"), qos::latched())?;
    let cmd_topic = node.resolve(&format!("{base}cmd_vel"));
    let mut cmd_vel: Option<Writer<TwistStamped>> = match batches {
        Some(_) => None,
        None => Some(node.writer(&cmd_topic, qos::reliable(10))?),
    };
    waiter.register(&mut weights, 1)?;
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed.wrapping_add(agent as u64));
    let mut stats = PolicyStats::default();
    let mut input = vec![0.0f32; obs_dim];
    let mut version = None;
    // The header and velocity of the last command, to repeat it for a resent observation.
    let mut last_command: Option<(Header, Vector3)> = None;
    // The last batch answered, to repeat it for a batch sent again.
    let mut last_batch: Option<CommandBatch> = None;
    let source = if file.is_empty() {
        format!("/{ns}/policy_weights")
    } else {
        file.clone()
    };
    node.log(&format!("driving {name} of {game}; weights from {source}"));
    let mut explore = p.explore;
    let mut period = Duration::from_secs_f64(1.0 / p.rate);
    let mut next_answer = std::time::Instant::now();
    // The own odometry stamp last answered (inputs odometry).
    let mut answered_stamp = None;
    let mut params_seen = node.params_generation();
    let mut diagnostics = Diagnostics::new(&node)?;
    let mut refusals = Since::default();
    while !stop.load(Ordering::Relaxed) {
        if diagnostics.due() {
            let (refused, _) = refusals.grew(stats.rejected, std::time::Instant::now());
            let waiting = standard.as_ref().and_then(StandardInputs::missing);
            let mut health = policy_health(&stats, version, policy.is_some(), refused, &source);
            if let Some(what) = waiting {
                health.error(format!("no observation: {what}"));
            }
            diagnostics.send(node.now(), &health, &format!("driving {name}"));
        }
        while let Ok(Some((w, _))) = weights.take() {
            if !file.is_empty() {
                continue;
            }
            let fit = weights_fit(&w, agent, obs_dim).and_then(|()| {
                crate::weights::policy_from_message(&w, noise).map_err(|e| e.to_string())
            });
            let p = match fit {
                Ok(p) => p,
                Err(e) => {
                    node.warn_refusal(
                        &mut stats.rejected,
                        &format!("refused weights for {name}: {e}"),
                    );
                    continue;
                }
            };
            if version.is_none() {
                node.log(&format!(
                    "first weights: version {} (trainer step {})",
                    w.version, w.train_step
                ));
            }
            version = Some(w.version);
            policy = Some(p);
            stats.weights += 1;
        }
        // A set of `explore` or `rate` (from rclpy, say) applies from the next answer on.
        if node.params_generation() != params_seen {
            params_seen = node.params_generation();
            let now = node.params().read::<PolicyParams>()?;
            explore = now.explore;
            period = Duration::from_secs_f64(1.0 / now.rate);
            next_answer = next_answer.min(std::time::Instant::now() + period);
        }
        if let Some((batches, answers)) = batches.as_mut() {
            let mut answered = false;
            while let Ok(Some((batch, _))) = batches.take() {
                let Some(p) = policy.as_ref() else { continue };
                if let Some(last) = last_batch
                    .as_ref()
                    .filter(|c| c.header.stamp == batch.header.stamp && c.worlds == batch.worlds)
                {
                    node.write(answers, last.clone())?;
                    stats.repeated += 1;
                    answered = true;
                    continue;
                }
                match answer_batch(&batch, agent, obs_dim, p, explore, &mut rng, command_speed) {
                    Ok(answer) => {
                        stats.commands += answer.linear.len() as u64;
                        node.write(answers, answer.clone())?;
                        last_batch = Some(answer);
                        answered = true;
                    }
                    Err(e) => {
                        let what = format!("refused an observation batch for {name}: {e}");
                        node.warn_refusal(&mut stats.rejected, &what);
                    }
                }
            }
            if !answered {
                waiter.wait(Duration::from_millis(100));
            }
            continue;
        }
        let Some(cmd_vel) = cmd_vel.as_mut() else {
            continue;
        };
        if let Some(inputs) = standard.as_mut() {
            inputs.take();
            let wait = next_answer.saturating_duration_since(std::time::Instant::now());
            if !wait.is_zero() {
                waiter.wait(wait.min(Duration::from_millis(100)));
                continue;
            }
            next_answer = std::time::Instant::now() + period;
            let (Some(p), Some((header, obs))) = (policy.as_mut(), inputs.observation()) else {
                continue;
            };
            // Only a newer own odometry is answered: a stack whose odometry stopped gets no
            // command (its own timeout stops the robot) rather than one of a frozen state.
            if answered_stamp == Some(header.stamp) {
                continue;
            }
            answered_stamp = Some(header.stamp);
            let linear = fill_input(&obs.to_vec(), &mut input)
                .and_then(|()| velocity_for(p, &input, explore, &mut rng, command_speed));
            match linear {
                // Stamped with the newest own odometry, in its frame (the agent's odom,
                // which the simulator takes as the world frame).
                Ok(linear) => {
                    node.write(cmd_vel, command(&header, linear))?;
                    stats.commands += 1;
                }
                Err(e) => {
                    let what = format!("refused the odometry and poses for {name}: {e}");
                    node.warn_refusal(&mut stats.rejected, &what);
                }
            }
            continue;
        }
        let Some(observations) = observations.as_mut() else {
            continue;
        };
        let mut answered = false;
        while let Ok(Some((obs, _))) = observations.take() {
            let Some(p) = policy.as_mut() else { continue };
            // A message that cannot be acted on is refused, never the end of the node.
            let refuse = |stats: &mut PolicyStats, e: String| {
                let what = format!("refused an observation for {name}: {e}");
                node.warn_refusal(&mut stats.rejected, &what);
            };
            if let Err(e) = network_input(&obs, agent, &mut input) {
                refuse(&mut stats, e);
                continue;
            }
            // The lock-step simulator sends an observation again when our command was
            // lost: answer it with the same command.
            if let Some((header, linear)) = last_command
                .as_ref()
                .filter(|(h, _)| h.stamp == obs.header.stamp)
            {
                node.write(cmd_vel, command(header, *linear))?;
                stats.repeated += 1;
                answered = true;
                continue;
            }
            let linear = match velocity_for(p, &input, explore, &mut rng, command_speed) {
                Ok(v) => v,
                Err(e) => {
                    refuse(&mut stats, e);
                    continue;
                }
            };
            node.write(cmd_vel, command(&obs.header, linear))?;
            last_command = Some((obs.header, linear));
            stats.commands += 1;
            answered = true;
        }
        if !answered {
            waiter.wait(Duration::from_millis(100));
        }
    }
    node.log(&format!(
        "stopped: {} commands ({} repeated), {} weight messages (latest version {}), {} messages refused",
        stats.commands,
        stats.repeated,
        stats.weights,
        version.map_or("none".to_string(), |v| v.to_string()),
        stats.rejected
    ));
    Ok(stats)
}

/// A policy node's health: its weights (from `source`) and what it refused; `refused`
/// since the last report.
fn policy_health(
    stats: &PolicyStats,
    version: Option<u64>,
    has_policy: bool,
    refused: u64,
    source: &str,
) -> Health {
    let mut h = Health::new();
    h.value("weights from", source)
        .value(
            "weights version",
            version.map_or("none".to_string(), |v| v.to_string()),
        )
        .value("weights messages", stats.weights)
        .value("commands", stats.commands)
        .value("repeated commands", stats.repeated)
        .value("refused messages", stats.rejected);
    if !has_policy {
        h.error(format!("no weights yet: cannot act (waiting for {source})"));
    }
    if refused > 0 {
        h.warn(format!(
            "{refused} messages refused (bad weights or observations) in the last report period"
        ));
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use maddpg_msgs::StepMeta;
    use maddpg_world::{AgentId, Env};

    fn uav_observation() -> AgentObservation {
        let env = Env::new(GameName::RangerPoacherUav, 3, 50);
        let meta = StepMeta {
            stamp: Default::default(),
            episode: 0,
            step: 0,
            stream_id: "/simulator".into(),
        };
        AgentObservation::from_observation(&env.game().observation(AgentId(2)), &meta)
    }

    #[test]
    fn odometry_inputs_need_one_topic_per_agent_before_any_dds() {
        let mut t = params();
        let at_start = |t: &mut ParamTable, name: &str, value: serde_json::Value| {
            t.apply_json(name, &value, "command line").unwrap();
        };
        at_start(&mut t, "inputs", serde_json::json!("odometry"));
        at_start(
            &mut t,
            "odom_topics",
            serde_json::json!(["/a/odom", "/b/odom"]),
        );
        let p = t.read::<PolicyParams>().unwrap();
        let e = setup(&p, "/uav").err().expect("refused").to_string();
        assert!(
            e.contains("odom_topics") && e.contains("2 topics for the 3 agents"),
            "{e}"
        );
        at_start(&mut t, "odom_topics", serde_json::json!([]));
        assert!(setup(&t.read::<PolicyParams>().unwrap(), "/uav").is_ok());
    }

    #[test]
    fn health_is_an_error_without_weights_and_a_warning_on_refusals() {
        let stats = PolicyStats {
            rejected: 3,
            ..PolicyStats::default()
        };
        let h = policy_health(&stats, None, false, 0, "/uav/policy_weights");
        assert_eq!(h.level(), crate::diagnostics::Level::Error);
        let s = h.status("/uav/policy", "driving");
        assert!(s.message.contains("/uav/policy_weights"), "{}", s.message);
        let h = policy_health(&stats, Some(4), true, 1, "/uav/policy_weights");
        assert_eq!(h.level(), crate::diagnostics::Level::Warn);
        let s = h.status("/uav/policy", "driving");
        let value = |k: &str| {
            s.values
                .iter()
                .find(|v| v.key == k)
                .map(|v| v.value.clone())
        };
        assert_eq!(value("weights version").as_deref(), Some("4"));
        assert_eq!(value("refused messages").as_deref(), Some("3"));
        let h = policy_health(&stats, Some(4), true, 0, "/uav/policy_weights");
        assert_eq!(h.level(), crate::diagnostics::Level::Ok);
    }

    #[test]
    fn a_real_observation_is_the_networks_input() {
        let mut input = vec![0.0f32; 34];
        network_input(&uav_observation(), 2, &mut input).unwrap();
        assert!(input.iter().all(|x| x.is_finite()) && input.iter().any(|&x| x != 0.0));
    }

    #[test]
    fn finite_values_beyond_f32_and_wrong_sizes_are_refused() {
        // 1e300 m is a finite f64, so the message itself is well-formed; the network's
        // f32 input would be infinite, which the actor refuses: the node must not act.
        let mut far = uav_observation();
        far.position.x = 1e300;
        let mut input = vec![0.0f32; 34];
        let e = network_input(&far, 2, &mut input).unwrap_err();
        assert!(e.contains("beyond what an f32 holds"), "{e}");
        let mut short = vec![0.0f32; 4];
        let e = network_input(&uav_observation(), 2, &mut short).unwrap_err();
        assert!(e.contains("the agent needs 4"), "{e}");
        let e = network_input(&uav_observation(), 1, &mut input).unwrap_err();
        assert!(
            e.contains("observation of agent 2; this node drives agent 1"),
            "{e}"
        );
    }

    #[test]
    fn a_batch_is_answered_world_by_world_as_single_observations_are() {
        use maddpg_learn::{ActorHead, CriticAction};
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let head = ActorHead::Gumbel;
        let mut policy = Policy::new(34, &[16], head, CriticAction::Movement, &mut rng).unwrap();
        let inputs: Vec<f32> = (0..3 * 34)
            .map(|i| ((i * 7) % 13) as f32 * 0.1 - 0.6)
            .collect();
        let batch = AgentObservationBatch {
            agent_id: 2,
            obs_dim: 34,
            worlds: vec![1, 4, 5],
            inputs: inputs.clone(),
            ..AgentObservationBatch::default()
        };
        let answer = answer_batch(&batch, 2, 34, &policy, false, &mut rng, 1.5).unwrap();
        assert_eq!((answer.worlds.clone(), answer.agent_id), (vec![1, 4, 5], 2));
        for (w, linear) in answer.linear.iter().enumerate() {
            let one = &inputs[w * 34..(w + 1) * 34];
            let alone = velocity_for(&mut policy, one, false, &mut rng, 1.5).unwrap();
            assert!((linear.x - alone.x).abs() < 1e-6 && (linear.y - alone.y).abs() < 1e-6);
        }
        let refused = |b: AgentObservationBatch| {
            answer_batch(
                &b,
                2,
                34,
                &policy,
                false,
                &mut ChaCha8Rng::seed_from_u64(0),
                1.5,
            )
            .unwrap_err()
        };
        assert!(
            refused(AgentObservationBatch {
                agent_id: 1,
                ..batch.clone()
            })
            .contains("agent 1")
        );
        let short = AgentObservationBatch {
            inputs: inputs[..2 * 34].to_vec(),
            ..batch.clone()
        };
        assert!(refused(short).contains("3 worlds"));
        let simple_sized = AgentObservationBatch {
            obs_dim: 4,
            inputs: inputs[..3 * 4].to_vec(),
            ..batch.clone()
        };
        assert!(refused(simple_sized).contains("needs 34 per world"));
        let empty = AgentObservationBatch {
            worlds: vec![],
            inputs: vec![],
            ..batch.clone()
        };
        assert!(refused(empty).contains("no worlds"));
        let mut nan = batch;
        nan.inputs[40] = f32::NAN;
        assert!(refused(nan).contains("input 40"));
    }

    #[test]
    fn weights_of_another_agent_or_input_size_are_not_this_nodes() {
        let w = PolicyWeights {
            agent_id: 2,
            layer_sizes: vec![34, 64, 64, 5],
            ..PolicyWeights::default()
        };
        assert!(weights_fit(&w, 2, 34).is_ok());
        let e = weights_fit(&w, 1, 34).unwrap_err();
        assert!(
            e.contains("for agent 2") && e.contains("not for agent 1"),
            "{e}"
        );
        assert!(weights_fit(&w, 2, 4).is_err());
        let empty = PolicyWeights {
            agent_id: 2,
            ..PolicyWeights::default()
        };
        assert!(weights_fit(&empty, 2, 34).is_err());
    }
}
