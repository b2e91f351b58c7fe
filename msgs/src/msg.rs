//! This package's messages (`maddpg_msgs/msg/*`), field for field as in `msg/*.msg`, whose
//! comments document every field (units, frames, sizes).

use crate::geometry_msgs::{Point, Vector3};
use crate::std_msgs::Header;

ros_message! {
    /// Another agent as the observer of an [`AgentObservation`] perceives it.
    #[derive(Default)]
    pub struct OtherAgent: "maddpg_msgs" / "OtherAgent" {
        /// Its index in the game's agent order.
        pub id: u8 => "uint8",
        /// Its name (its namespace).
        pub name: String => "string",
        /// Whether the observer sees it now.
        pub visible: bool => "bool",
        /// Absolute position, world frame, m (z = 0); meaningful only when visible.
        pub position: Point => "geometry_msgs/Point",
        /// Absolute velocity, world frame, m/s (z = 0); meaningful only when visible.
        pub velocity: Vector3 => "geometry_msgs/Vector3",
    }
}

ros_message! {
    /// What one agent perceives at one step, structured (`/<agent>/observation`).
    #[derive(Default)]
    pub struct AgentObservation: "maddpg_msgs" / "AgentObservation" {
        /// Stamp: simulation time of the step; frame: `world`.
        pub header: Header => "std_msgs/Header",
        /// The game: `simple` or `ranger_poacher_uav`.
        pub scenario: String => "string",
        /// The observer's index in the game's agent order.
        pub agent_id: u8 => "uint8",
        /// The observer's name.
        pub agent_name: String => "string",
        /// Own absolute position, world frame, m (z = 0).
        pub position: Point => "geometry_msgs/Point",
        /// Own absolute velocity, world frame, m/s (z = 0).
        pub velocity: Vector3 => "geometry_msgs/Vector3",
        /// Every other agent, in id order skipping the observer.
        pub others: Vec<OtherAgent> => "maddpg_msgs/OtherAgent[]",
        /// The animals' (landmarks') absolute positions, world frame, m.
        pub animals: Vec<Point> => "geometry_msgs/Point[]",
        /// Per animal: consecutive steps the poacher has been on it (capture at 20).
        pub capture_steps: Vec<u32> => "uint32[]",
        /// Episode index in the simulator's stream.
        pub episode: u64 => "uint64",
        /// Steps taken in the episode (0 after a reset).
        pub step: u32 => "uint32",
        /// Which simulator produced it.
        pub stream_id: String => "string",
    }
}

ros_message! {
    /// One agent's network inputs in each world of a vectorized simulator
    /// (`/<agent>/observation_batch`).
    #[derive(Default)]
    pub struct AgentObservationBatch: "maddpg_msgs" / "AgentObservationBatch" {
        /// Stamp: the simulator's step, the same for every world; frame: `world`.
        pub header: Header => "std_msgs/Header",
        /// The game: `simple` or `ranger_poacher_uav`.
        pub scenario: String => "string",
        /// The observer's index in the game's agent order.
        pub agent_id: u8 => "uint8",
        /// The observer's name.
        pub agent_name: String => "string",
        /// Length of one world's network input.
        pub obs_dim: u32 => "uint32",
        /// The worlds that step now, ascending.
        pub worlds: Vec<u32> => "uint32[]",
        /// Per world: episode index in that world's stream.
        pub episodes: Vec<u64> => "uint64[]",
        /// Per world: steps taken in the episode.
        pub steps: Vec<u32> => "uint32[]",
        /// Per world: its network input (`obs_dim` values), concatenated.
        pub inputs: Vec<f32> => "float32[]",
        /// The simulator's stream id.
        pub stream_id: String => "string",
    }
}

ros_message! {
    /// One agent's velocity commands for each world of an [`AgentObservationBatch`]
    /// (`/<agent>/command_batch`).
    #[derive(Default)]
    pub struct CommandBatch: "maddpg_msgs" / "CommandBatch" {
        /// Stamp: the observation batch's; frame: `world` (or empty).
        pub header: Header => "std_msgs/Header",
        /// The commanding agent's index.
        pub agent_id: u8 => "uint8",
        /// The worlds answered, as in the observation batch.
        pub worlds: Vec<u32> => "uint32[]",
        /// Per world: linear velocity, m/s, world frame (z ignored).
        pub linear: Vec<Vector3> => "geometry_msgs/Vector3[]",
    }
}

ros_message! {
    /// One environment step for the trainer's replay buffer (an element of a [`TransitionBatch`]).
    #[derive(Default)]
    pub struct Transition: "maddpg_msgs" / "Transition" {
        /// Which simulator produced it.
        pub stream_id: String => "string",
        /// Episode index in that simulator's stream.
        pub episode: u64 => "uint64",
        /// 1-based step of the episode (`next_obs` was seen after `step` steps).
        pub step: u32 => "uint32",
        /// Per agent, its observation length.
        pub obs_dims: Vec<u32> => "uint32[]",
        /// Every agent's observation before the step, concatenated.
        pub obs: Vec<f32> => "float32[]",
        /// Every agent's observation after the step, concatenated.
        pub next_obs: Vec<f32> => "float32[]",
        /// Every agent's control `u`, 2 per agent.
        pub actions: Vec<f32> => "float32[]",
        /// Per agent, the reward to train on.
        pub rewards: Vec<f32> => "float32[]",
        /// Per agent, the game's original reward.
        pub original_rewards: Vec<f32> => "float32[]",
        /// The game reached a terminal state (not the time limit).
        pub done: bool => "bool",
        /// The episode is over after this step (done or the time limit).
        pub episode_over: bool => "bool",
    }
}

ros_message! {
    /// Consecutive steps of one stream, never spanning two episodes (`/maddpg/transitions`).
    #[derive(Default)]
    pub struct TransitionBatch: "maddpg_msgs" / "TransitionBatch" {
        /// The steps, oldest first.
        pub transitions: Vec<Transition> => "maddpg_msgs/Transition[]",
    }
}

ros_message! {
    /// A finished episode (`/maddpg/episodes`).
    #[derive(Default)]
    pub struct Episode: "maddpg_msgs" / "Episode" {
        /// Which simulator ran it.
        pub stream_id: String => "string",
        /// Episode index in that simulator's stream.
        pub episode: u64 => "uint64",
        /// [`Episode::TIMEOUT`], [`Episode::POACHER_CAUGHT`] or [`Episode::ANIMAL_CAPTURED`].
        pub outcome: u8 => "uint8",
        /// The captured animal, or -1.
        pub animal: i32 => "int32",
        /// Steps the episode lasted.
        pub steps: u32 => "uint32",
        /// Per agent, the sum of the original rewards.
        pub returns: Vec<f64> => "float64[]",
        /// `simple` only: final distance to the landmark, m; NaN otherwise.
        pub final_distance: f64 => "float64",
    }
    constants {
        /// The time limit ran out.
        TIMEOUT: u8 => "uint8" = 0;
        /// The ranger caught the poacher.
        POACHER_CAUGHT: u8 => "uint8" = 1;
        /// The poacher captured an animal.
        ANIMAL_CAPTURED: u8 => "uint8" = 2;
    }
}

ros_message! {
    /// One agent's actor network (`/<agent>/policy_weights`).
    #[derive(Default)]
    pub struct PolicyWeights: "maddpg_msgs" / "PolicyWeights" {
        /// The agent's index.
        pub agent_id: u8 => "uint8",
        /// The agent's name.
        pub agent_name: String => "string",
        /// Increases with every message for this agent.
        pub version: u64 => "uint64",
        /// The trainer's step count when the weights were taken.
        pub train_step: u64 => "uint64",
        /// `[input, hidden.., output]`.
        pub layer_sizes: Vec<u32> => "uint32[]",
        /// `gumbel` or `tanh`.
        pub actor_head: String => "string",
        /// Per layer: weight (`fan_in x fan_out`, row-major), then bias; as `Mlp::params()`.
        pub params: Vec<f32> => "float32[]",
    }
}

ros_message! {
    /// How training is going (`/maddpg/training_status`).
    #[derive(Default)]
    pub struct TrainingStatus: "maddpg_msgs" / "TrainingStatus" {
        /// Episodes finished.
        pub episodes: u64 => "uint64",
        /// Environment steps seen.
        pub train_step: u64 => "uint64",
        /// Update rounds done.
        pub updates: u64 => "uint64",
        /// Transitions in the replay buffer.
        pub buffer_len: u64 => "uint64",
        /// Per agent: mean original return of the recent episodes.
        pub mean_recent_returns: Vec<f64> => "float64[]",
        /// Per agent: critic loss of the last update round.
        pub q_loss: Vec<f32> => "float32[]",
        /// Per agent: actor loss of the last update round.
        pub p_loss: Vec<f32> => "float32[]",
        /// Messages dropped for not fitting the game.
        pub rejected_messages: u64 => "uint64",
        /// What the trainer is doing ([`crate::NodeState`]: `waiting`, `warming_up`,
        /// `training`, `finished`, `stopped`).
        pub state: String => "string",
        /// Per stream: its `stream_id`.
        pub stream_ids: Vec<String> => "string[]",
        /// Per stream, as `stream_ids`: transitions taken from its current publisher.
        pub stream_transitions: Vec<u64> => "uint64[]",
    }
}

ros_message! {
    /// What a simulator has done and refused (`/maddpg/simulator_status`).
    #[derive(Default)]
    pub struct SimulatorStatus: "maddpg_msgs" / "SimulatorStatus" {
        /// The stream this simulator plays.
        pub stream_id: String => "string",
        /// [`crate::NodeState`]: `running`, `paused`, `finished` or `stopped`.
        pub state: String => "string",
        /// Steps taken.
        pub steps: u64 => "uint64",
        /// Episodes finished.
        pub episodes: u64 => "uint64",
        /// Commands that did not come in time (the agent got zero).
        pub missed_commands: u64 => "uint64",
        /// Commands answering another step's stamp, ignored.
        pub stale_commands: u64 => "uint64",
        /// Commands with a NaN or infinite velocity, dropped.
        pub refused_commands: u64 => "uint64",
        /// Commands faster than the agent can be driven, applied as a full control.
        pub clamped_commands: u64 => "uint64",
        /// Agents driven with zero for want of a fresh command (realtime mode).
        pub silent_agents: Vec<String> => "string[]",
        /// Transitions published that the trainer has not yet said it took.
        pub transitions_unconfirmed: u64 => "uint64",
    }
}

ros_message! {
    /// `maddpg_msgs/srv/Step`'s request: advance a paused lock-step simulator.
    #[derive(Copy, Default)]
    pub struct StepRequest: "maddpg_msgs" / srv / "Step_Request" {
        /// How many steps to take; at least 1.
        pub steps: u32 => "uint32",
    }
}

ros_message! {
    /// `maddpg_msgs/srv/Step`'s response.
    #[derive(Default)]
    pub struct StepResponse: "maddpg_msgs" / srv / "Step_Response" {
        /// Whether the steps were taken.
        pub success: bool => "bool",
        /// What was done, or why it was refused.
        pub message: String => "string",
        /// The simulator's step count (its /clock tick) after them.
        pub sim_step: u64 => "uint64",
    }
}
