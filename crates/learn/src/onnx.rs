//! A trained actor as an ONNX model, what robot stacks run a policy with (onnxruntime in
//! any language, tract in Rust): `policy/<agent>.onnx` in every run folder.
//!
//! The model takes `obs` (float32, `[batch, n]`, the network input in
//! `GameObservation::encode` order) and gives `control` (the deterministic `u` in
//! [-1, 1]^2, `[batch, 2]`) and `velocity` (`u` times the agent's command speed: the
//! `cmd_vel` linear x/y in m/s, world frame, as the policy node sends it). Hidden layers
//! are `Relu(Gemm)`; the gumbel head is `Softmax` then the fixed map
//! `u = (a1 - a2, a3 - a4)` as a `MatMul`; the tanh head is `Tanh`. Opset 17, IR 8, a
//! dynamic batch dimension, and metadata saying the game, agent, layout, head and units.
//!
//! The protobuf messages are the few of `onnx.proto` the model needs, field numbers as
//! there, encoded by `prost`.

use std::path::{Path, PathBuf};

use maddpg_world::GameName;

use crate::files::write_atomic;
use crate::maddpg::{ActorHead, Policy};
use crate::policy_file::{PolicyFileError, head_name};

/// The ONNX operator set the models use.
pub const OPSET: i64 = 17;
/// The ONNX IR version of opset 17.
pub const IR_VERSION: i64 = 8;
/// The folder of a run holding the models.
pub const ONNX_DIR: &str = "policy";

/// `onnx.proto`'s messages, as far as a policy model needs them.
mod proto {
    #![allow(missing_docs)]

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ModelProto {
        #[prost(int64, tag = "1")]
        pub ir_version: i64,
        #[prost(string, tag = "2")]
        pub producer_name: String,
        #[prost(string, tag = "3")]
        pub producer_version: String,
        #[prost(string, tag = "6")]
        pub doc_string: String,
        #[prost(message, optional, tag = "7")]
        pub graph: Option<GraphProto>,
        #[prost(message, repeated, tag = "8")]
        pub opset_import: Vec<OperatorSetIdProto>,
        #[prost(message, repeated, tag = "14")]
        pub metadata_props: Vec<StringStringEntryProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct OperatorSetIdProto {
        #[prost(string, tag = "1")]
        pub domain: String,
        #[prost(int64, tag = "2")]
        pub version: i64,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct StringStringEntryProto {
        #[prost(string, tag = "1")]
        pub key: String,
        #[prost(string, tag = "2")]
        pub value: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct GraphProto {
        #[prost(message, repeated, tag = "1")]
        pub node: Vec<NodeProto>,
        #[prost(string, tag = "2")]
        pub name: String,
        #[prost(message, repeated, tag = "5")]
        pub initializer: Vec<TensorProto>,
        #[prost(string, tag = "10")]
        pub doc_string: String,
        #[prost(message, repeated, tag = "11")]
        pub input: Vec<ValueInfoProto>,
        #[prost(message, repeated, tag = "12")]
        pub output: Vec<ValueInfoProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct NodeProto {
        #[prost(string, repeated, tag = "1")]
        pub input: Vec<String>,
        #[prost(string, repeated, tag = "2")]
        pub output: Vec<String>,
        #[prost(string, tag = "3")]
        pub name: String,
        #[prost(string, tag = "4")]
        pub op_type: String,
        #[prost(message, repeated, tag = "5")]
        pub attribute: Vec<AttributeProto>,
    }

    /// `AttributeProto.type`: INT.
    pub const ATTRIBUTE_INT: i32 = 2;

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct AttributeProto {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(int64, tag = "3")]
        pub i: i64,
        #[prost(int32, tag = "20")]
        pub r#type: i32,
    }

    /// `TensorProto.DataType`: FLOAT.
    pub const FLOAT: i32 = 1;

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorProto {
        #[prost(int64, repeated, tag = "1")]
        pub dims: Vec<i64>,
        #[prost(int32, tag = "2")]
        pub data_type: i32,
        #[prost(float, repeated, tag = "4")]
        pub float_data: Vec<f32>,
        #[prost(string, tag = "8")]
        pub name: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ValueInfoProto {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(message, optional, tag = "2")]
        pub r#type: Option<TypeProto>,
        #[prost(string, tag = "3")]
        pub doc_string: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TypeProto {
        #[prost(message, optional, tag = "1")]
        pub tensor_type: Option<TensorTypeProto>,
    }

    /// `TypeProto.Tensor`.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorTypeProto {
        #[prost(int32, tag = "1")]
        pub elem_type: i32,
        #[prost(message, optional, tag = "2")]
        pub shape: Option<TensorShapeProto>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorShapeProto {
        #[prost(message, repeated, tag = "1")]
        pub dim: Vec<Dimension>,
    }

    /// `TensorShapeProto.Dimension`: a size or a named (dynamic) one.
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Dimension {
        #[prost(oneof = "DimValue", tags = "1, 2")]
        pub value: Option<DimValue>,
    }

    #[derive(Clone, PartialEq, prost::Oneof)]
    pub enum DimValue {
        #[prost(int64, tag = "1")]
        DimValue(i64),
        #[prost(string, tag = "2")]
        DimParam(String),
    }
}

use proto::*;

/// The name of the dynamic batch dimension.
const BATCH: &str = "batch";

fn float_input(name: &str, width: usize, doc: &str) -> ValueInfoProto {
    ValueInfoProto {
        name: name.to_string(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: FLOAT,
                shape: Some(TensorShapeProto {
                    dim: vec![
                        Dimension {
                            value: Some(DimValue::DimParam(BATCH.into())),
                        },
                        Dimension {
                            value: Some(DimValue::DimValue(width as i64)),
                        },
                    ],
                }),
            }),
        }),
        doc_string: doc.to_string(),
    }
}

fn tensor(name: &str, dims: &[usize], data: Vec<f32>) -> TensorProto {
    TensorProto {
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        float_data: data,
        name: name.to_string(),
    }
}

fn node(op: &str, inputs: &[&str], output: &str) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.to_string()],
        name: format!("{op}:{output}"),
        op_type: op.to_string(),
        attribute: Vec::new(),
    }
}

fn int_attribute(name: &str, i: i64) -> AttributeProto {
    AttributeProto {
        name: name.to_string(),
        i,
        r#type: ATTRIBUTE_INT,
    }
}

/// What a model says about itself, besides its network.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    /// The game.
    pub game: GameName,
    /// The agent's id.
    pub agent: usize,
    /// Its speed at a full control, m/s (the world's `accel * dt / (mass * damping)`).
    pub command_speed: f64,
}

/// The ONNX model of `policy`, agent `info.agent` of `info.game`.
pub fn actor_model(policy: &Policy, info: &ModelInfo) -> Vec<u8> {
    use prost::Message;
    let net = policy.network();
    let spec = info.game.spec();
    let agent = spec.agent_names[info.agent];
    let mut initializer = Vec::new();
    let mut nodes = Vec::new();
    let mut last = "obs".to_string();
    let layers = net.num_layers();
    for (l, pair) in net.tensors().chunks(2).enumerate() {
        let (w, b) = (&pair[0], &pair[1]);
        let (wn, bn) = (format!("fc{l}.weight"), format!("fc{l}.bias"));
        initializer.push(tensor(&wn, &w.shape, w.data.to_vec()));
        initializer.push(tensor(&bn, &b.shape, b.data.to_vec()));
        let z = format!("fc{l}");
        nodes.push(node("Gemm", &[&last, &wn, &bn], &z));
        last = if l + 1 < layers {
            let h = format!("relu{l}");
            nodes.push(node("Relu", &[&z], &h));
            h
        } else {
            z
        };
    }
    match policy.head() {
        ActorHead::Gumbel => {
            let mut softmax = node("Softmax", &[&last], "movement");
            softmax.attribute.push(int_attribute("axis", -1));
            nodes.push(softmax);
            // u = (a1 - a2, a3 - a4): the movement vector times a fixed 5 x 2 matrix.
            let map = vec![0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, -1.0];
            initializer.push(tensor("movement_to_control", &[5, 2], map));
            nodes.push(node(
                "MatMul",
                &["movement", "movement_to_control"],
                "control",
            ));
        }
        ActorHead::Tanh { .. } => nodes.push(node("Tanh", &[&last], "control")),
    }
    initializer.push(tensor(
        "command_speed",
        &[1],
        vec![info.command_speed as f32],
    ));
    nodes.push(node("Mul", &["control", "command_speed"], "velocity"));
    let head = head_name(policy.head());
    let meta = [
        ("format", "maddpg-onnx-policy".to_string()),
        ("version", "1".to_string()),
        ("game", info.game.as_str().to_string()),
        ("agent", agent.to_string()),
        ("agent_id", info.agent.to_string()),
        ("obs_dim", net.input_dim().to_string()),
        ("observation_layout", spec.obs_layout.to_string()),
        ("actor_head", head.to_string()),
        ("command_speed", format!("{}", info.command_speed)),
        (
            "units",
            "obs: as observation_layout; control: u in [-1, 1] per axis; velocity: m/s, world frame (cmd_vel linear x, y)"
                .to_string(),
        ),
    ];
    let model = ModelProto {
        ir_version: IR_VERSION,
        producer_name: "maddpg".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: format!("The deterministic {head} actor of {agent} in {}", info.game),
        graph: Some(GraphProto {
            node: nodes,
            name: format!("{}_{agent}_actor", info.game),
            initializer,
            doc_string: String::new(),
            input: vec![float_input(
                "obs",
                net.input_dim(),
                "the network input, in observation_layout order",
            )],
            output: vec![
                float_input("control", 2, "the deterministic control u"),
                float_input(
                    "velocity",
                    2,
                    "u times command_speed: cmd_vel linear x, y in m/s, world frame",
                ),
            ],
        }),
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: OPSET,
        }],
        metadata_props: meta
            .into_iter()
            .map(|(key, value)| StringStringEntryProto {
                key: key.to_string(),
                value,
            })
            .collect(),
    };
    model.encode_to_vec()
}

/// Writes `policy/<agent>.onnx` for every agent of `policies` (a game's, in id order)
/// into `dir`; the files written.
pub fn write_models(
    dir: &Path,
    game: GameName,
    policies: &[Policy],
) -> Result<Vec<PathBuf>, PolicyFileError> {
    let out = dir.join(ONNX_DIR);
    std::fs::create_dir_all(&out).map_err(|e| PolicyFileError {
        path: out.display().to_string(),
        message: format!("cannot make the folder: {e}"),
        source: Some(e),
    })?;
    let world = game.build();
    let mut written = Vec::with_capacity(policies.len());
    for (i, policy) in policies.iter().enumerate() {
        let info = ModelInfo {
            game,
            agent: i,
            command_speed: world.world().command_speed(i),
        };
        let path = out.join(format!("{}.onnx", game.spec().agent_names[i]));
        write_atomic(&path, &actor_model(policy, &info)).map_err(|e| PolicyFileError {
            path: path.display().to_string(),
            message: format!("cannot write: {e}"),
            source: Some(e),
        })?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maddpg::{Algorithm, Config, Maddpg};
    use prost::Message;

    /// Freshly initialised actors of every agent of `game` with `head`.
    pub(crate) fn policies(game: GameName, head: ActorHead) -> Vec<Policy> {
        let config = Config {
            actor_head: head,
            batch_size: 4,
            buffer_capacity: 1000,
            max_episode_len: 25,
            ..Config::default()
        };
        let dims = game.obs_dims();
        let algorithms = vec![Algorithm::Maddpg; dims.len()];
        let learner = Maddpg::new(dims, &algorithms, config, 7).unwrap();
        (0..dims.len())
            .map(|i| learner.policy(i).unwrap().clone())
            .collect()
    }

    #[test]
    fn a_model_reads_back_with_its_layers_outputs_and_metadata() {
        let ps = policies(GameName::RangerPoacherUav, ActorHead::Gumbel);
        let info = ModelInfo {
            game: GameName::RangerPoacherUav,
            agent: 2,
            command_speed: 1.2,
        };
        let bytes = actor_model(&ps[2], &info);
        let m = ModelProto::decode(bytes.as_slice()).unwrap();
        assert_eq!((m.ir_version, m.opset_import[0].version), (8, 17));
        let g = m.graph.unwrap();
        let ops: Vec<&str> = g.node.iter().map(|n| n.op_type.as_str()).collect();
        assert_eq!(
            ops,
            [
                "Gemm", "Relu", "Gemm", "Relu", "Gemm", "Softmax", "MatMul", "Mul"
            ]
        );
        let outputs: Vec<&str> = g.output.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(outputs, ["control", "velocity"]);
        let w0 = g
            .initializer
            .iter()
            .find(|t| t.name == "fc0.weight")
            .unwrap();
        assert_eq!(w0.dims, [34, 64]);
        assert_eq!(w0.float_data, ps[2].network().tensors()[0].data);
        let meta = |k: &str| {
            m.metadata_props
                .iter()
                .find(|e| e.key == k)
                .map(|e| e.value.clone())
        };
        assert_eq!(meta("agent").as_deref(), Some("uav"));
        assert_eq!(meta("actor_head").as_deref(), Some("gumbel"));
        assert!(meta("observation_layout").unwrap().contains("one-hot id"));
        let tanh = policies(GameName::Simple, ActorHead::Tanh { noise_std: 0.1 });
        let info = ModelInfo {
            game: GameName::Simple,
            agent: 0,
            command_speed: 1.0,
        };
        let m = ModelProto::decode(actor_model(&tanh[0], &info).as_slice()).unwrap();
        let ops: Vec<String> = m
            .graph
            .unwrap()
            .node
            .into_iter()
            .map(|n| n.op_type)
            .collect();
        assert_eq!(ops, ["Gemm", "Relu", "Gemm", "Relu", "Gemm", "Tanh", "Mul"]);
    }
}
