//! CDR encoding of every message type, with `cdr-encoding` (the serializer of RustDDS and
//! so of ros2-client): a round trip for each type, the size of the course game's actor
//! weights, and, when `$JAZZY_VENV` names a ROS 2 Jazzy venv with `maddpg_msgs` built into
//! it, a cross-check with rclpy's own serialization (`tests/cdr_check.py`: rclpy decodes
//! our bytes and encodes the same values; the bytes must agree except for alignment
//! padding, which Fast CDR leaves uninitialised). The check uses
//! serialization functions only: no rclpy.init(), no DDS participant, no network.

use std::path::{Path, PathBuf};
use std::process::Command;

use cdr_encoding::{from_bytes, to_vec};
use maddpg_msgs::builtin_interfaces::{Duration, Time};
use maddpg_msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use maddpg_msgs::geometry_msgs::{
    Point, Pose, PoseArray, PoseWithCovariance, Quaternion, Transform, TransformStamped, Twist,
    TwistStamped, TwistWithCovariance, Vector3,
};
use maddpg_msgs::nav_msgs::Odometry;
use maddpg_msgs::rosgraph_msgs::Clock;
use maddpg_msgs::sensor_msgs::CompressedImage;
use maddpg_msgs::std_msgs::{ColorRGBA, Header};
use maddpg_msgs::visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate};
use maddpg_msgs::*;
use maddpg_world::{AgentId, Control, Env, GameName, Vec2};
use serde_json::Value;

/// ROS 2 writes little-endian CDR on this hardware (the encapsulation header says which).
type LE = byteorder::LittleEndian;

/// The 4-byte encapsulation header of plain little-endian CDR (what ROS 2 writes and
/// RustDDS's CDR adapter prepends).
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

fn encode<T: RosMessage>(value: &T) -> Vec<u8> {
    let mut bytes = CDR_LE.to_vec();
    bytes.extend(to_vec::<T, LE>(value).expect("CDR serialization"));
    bytes
}

fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, String> {
    if bytes.len() < 4 || bytes[..2] != CDR_LE[..2] {
        return Err(format!(
            "not little-endian CDR: {:02x?}",
            &bytes[..bytes.len().min(4)]
        ));
    }
    let (value, used) = from_bytes::<T, LE>(&bytes[4..]).map_err(|e| e.to_string())?;
    // Fast CDR pads the data to a multiple of 4 bytes (a lone bool is written in 4),
    // without counting it in the encapsulation options: only that padding may follow.
    let data = bytes.len() - 4;
    if used != data && data != used.next_multiple_of(4) {
        return Err(format!("decoded {used} of {data} bytes"));
    }
    Ok(value)
}

/// Compares a decoded form with the sample: `Err` says how they differ.
type Check<I> = Box<dyn Fn(&I) -> Result<(), String>>;

/// One sample message, type-erased.
struct Case {
    type_name: &'static str,
    json: Value,
    cdr: Vec<u8>,
    from_json: Check<str>,
    from_cdr: Check<[u8]>,
}

fn case<T: RosMessage>(value: T) -> Case {
    let json = serde_json::to_value(&value).unwrap();
    let cdr = encode(&value);
    let (v1, v2) = (value.clone(), value);
    Case {
        type_name: T::TYPE_NAME,
        json,
        cdr,
        from_json: Box::new(move |text| {
            let got: T = serde_json::from_str(text).map_err(|e| e.to_string())?;
            (got == v1)
                .then_some(())
                .ok_or_else(|| format!("values differ:\n rust {v1:?}\n python {got:?}"))
        }),
        from_cdr: Box::new(move |bytes| {
            let got: T = decode(bytes)?;
            (got == v2)
                .then_some(())
                .ok_or_else(|| format!("values differ:\n rust {v2:?}\n decoded {got:?}"))
        }),
    }
}

fn header(sec: i32, frame: &str) -> Header {
    Header {
        stamp: Time {
            sec,
            nanosec: 123_456_789,
        },
        frame_id: frame.to_string(),
    }
}

fn rpu_observation() -> AgentObservation {
    let mut env = Env::new(GameName::RangerPoacherUav, 4, 50);
    for _ in 0..7 {
        env.step(&[
            Control(Vec2::new(0.3, -0.9)),
            Control(Vec2::new(-1.0, 0.2)),
            Control::ZERO,
        ]);
    }
    let meta = StepMeta {
        stamp: Time::from_nanos(700_000_000),
        episode: 12,
        step: env.step_in_episode(),
        stream_id: "sim-a".to_string(),
    };
    AgentObservation::from_observation(&env.game().observation(AgentId(1)), &meta)
}

fn actor_weights() -> PolicyWeights {
    let sizes = vec![34, 64, 64, 5];
    let n = PolicyWeights::param_count(&sizes);
    PolicyWeights {
        agent_id: 0,
        agent_name: "poacher".to_string(),
        version: 41,
        train_step: 123_456,
        layer_sizes: sizes,
        actor_head: "gumbel".to_string(),
        params: (0..n).map(|i| ((i as f32) * 0.618).sin() * 0.3).collect(),
    }
}

fn cov(scale: f64) -> [f64; 36] {
    std::array::from_fn(|i| if i % 7 == 0 { scale } else { i as f64 * 1e-3 })
}

fn marker() -> Marker {
    Marker {
        header: header(3, "world"),
        ns: "agents".to_string(),
        id: 7,
        r#type: Marker::SPHERE_LIST,
        action: Marker::ADD,
        pose: Pose {
            position: Point::planar(0.1, -0.2),
            orientation: Quaternion::default(),
        },
        scale: Vector3 {
            x: 0.15,
            y: 0.15,
            z: 0.01,
        },
        color: ColorRGBA {
            r: 0.85,
            g: 0.35,
            b: 0.35,
            a: 0.5,
        },
        lifetime: Duration {
            sec: 1,
            nanosec: 500,
        },
        frame_locked: true,
        points: vec![Point::planar(0.647, 0.268), Point::planar(-0.268, 0.647)],
        colors: vec![ColorRGBA::default(); 2],
        texture_resource: "embedded://t".to_string(),
        texture: CompressedImage {
            header: header(-1, "cam"),
            format: "png".to_string(),
            data: vec![0x89, b'P', b'N', b'G', 0, 255],
        },
        uv_coordinates: vec![UVCoordinate { u: 0.25, v: 0.75 }],
        text: "poacher 12/20".to_string(),
        mesh_resource: String::new(),
        mesh_file: MeshFile {
            filename: "m.stl".to_string(),
            data: vec![1, 2, 3],
        },
        mesh_use_embedded_materials: true,
    }
}

/// One sample of every message type of the crate, with odd string lengths, empty and
/// filled sequences and mixed alignments.
fn transform(parent: &str, child: &str) -> TransformStamped {
    TransformStamped {
        header: header(3, parent),
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3::planar(0.25, 0.125),
            rotation: Quaternion::from_yaw(-2.0),
        },
    }
}

fn diagnostic_status() -> DiagnosticStatus {
    DiagnosticStatus {
        level: DiagnosticStatus::WARN,
        name: "simulator: health".to_string(),
        message: "uav silent".to_string(),
        hardware_id: "/simulator".to_string(),
        values: vec![KeyValue {
            key: "steps".to_string(),
            value: "12".to_string(),
        }],
    }
}

fn cases() -> Vec<Case> {
    let simple = Env::new(GameName::Simple, 0, 25);
    let simple_obs = AgentObservation::from_observation(
        &simple.game().observation(AgentId(0)),
        &StepMeta::default(),
    );
    let twist = Twist {
        linear: Vector3::planar(0.5, -0.25),
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 1.5,
        },
    };
    let transition = Transition {
        stream_id: "sim-a".to_string(),
        episode: 3,
        step: 17,
        obs_dims: vec![34, 34, 34],
        obs: (0..102).map(|i| i as f32 * 0.01).collect(),
        next_obs: (0..102).map(|i| -(i as f32) * 0.02).collect(),
        actions: vec![0.5, -0.5, 1.0, 0.0, -1.0, 0.25],
        rewards: vec![0.1, -0.2, 0.3],
        original_rewards: vec![0.0, 0.0, -5.0],
        done: true,
        episode_over: true,
    };
    let cases = vec![
        case(OtherAgent {
            id: 2,
            name: "uav".to_string(),
            visible: true,
            position: Point::planar(0.1, 0.2),
            velocity: Vector3::planar(-0.3, 0.4),
        }),
        case(rpu_observation()),
        case(simple_obs),
        case(AgentObservationBatch {
            header: header(3, "world"),
            scenario: "ranger_poacher_uav".to_string(),
            agent_id: 2,
            agent_name: "uav".to_string(),
            obs_dim: 34,
            worlds: vec![0, 2, 5],
            episodes: vec![7, 6, 9],
            steps: vec![12, 0, 49],
            inputs: (0..102).map(|i| i as f32 * -0.03).collect(),
            stream_id: "/s2/simulator".to_string(),
        }),
        case(CommandBatch {
            header: header(3, "world"),
            agent_id: 2,
            worlds: vec![0, 2, 5],
            linear: vec![
                Vector3::planar(0.5, -0.25),
                Vector3::planar(-1.5, 0.0),
                Vector3::planar(0.0, 2.0),
            ],
        }),
        case(transition.clone()),
        case(TransitionBatch {
            transitions: vec![
                transition.clone(),
                Transition {
                    step: 18,
                    done: false,
                    ..transition
                },
            ],
        }),
        case(Episode {
            stream_id: "s".to_string(),
            episode: 99,
            outcome: Episode::ANIMAL_CAPTURED,
            animal: 6,
            steps: 38,
            returns: vec![1.25, -5.0, -5.0],
            final_distance: 0.75,
        }),
        case(actor_weights()),
        case(TrainingStatus {
            episodes: 1200,
            train_step: 60_000,
            updates: 590,
            buffer_len: 60_000,
            mean_recent_returns: vec![-0.5, 1.5, 1.5],
            q_loss: vec![0.25, 0.125, 0.5],
            p_loss: vec![],
            rejected_messages: 2,
            state: "training".to_string(),
            stream_ids: vec!["/s1/simulator".to_string(), "/s2/simulator".to_string()],
            stream_transitions: vec![30_000, 29_975],
        }),
        case(SimulatorStatus {
            stream_id: "/s1/simulator".to_string(),
            state: "running".to_string(),
            steps: 4_000_000_000,
            episodes: 80_000,
            missed_commands: 3,
            stale_commands: 1,
            refused_commands: 382,
            clamped_commands: 7,
            silent_agents: vec!["ranger".to_string(), "uav".to_string()],
            transitions_unconfirmed: 25,
        }),
        case(Time {
            sec: -2,
            nanosec: 300_000_000,
        }),
        case(Duration { sec: 5, nanosec: 1 }),
        case(header(10, "world")),
        case(ColorRGBA {
            r: 0.1,
            g: 0.2,
            b: 0.3,
            a: 1.0,
        }),
        case(Point {
            x: 1.0,
            y: -2.0,
            z: 3.5,
        }),
        case(Vector3::planar(0.25, 0.5)),
        case(Quaternion {
            x: 0.0,
            y: 0.0,
            z: std::f64::consts::FRAC_1_SQRT_2,
            w: std::f64::consts::FRAC_1_SQRT_2,
        }),
        case(Pose {
            position: Point::planar(0.3, 0.4),
            orientation: Quaternion::default(),
        }),
        case(twist),
        case(TwistStamped {
            header: header(1, "world"),
            twist,
        }),
        case(PoseWithCovariance {
            pose: Pose::default(),
            covariance: cov(0.01),
        }),
        case(TwistWithCovariance {
            twist,
            covariance: cov(0.02),
        }),
        case(Odometry {
            header: header(2, "world"),
            child_frame_id: "ranger".to_string(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point::planar(-0.4, 0.6),
                    orientation: Quaternion::default(),
                },
                covariance: cov(0.03),
            },
            twist: TwistWithCovariance {
                twist,
                covariance: cov(0.04),
            },
        }),
        case(Clock {
            clock: Time {
                sec: 12,
                nanosec: 100_000_000,
            },
        }),
        case(CompressedImage {
            header: header(0, "c"),
            format: "jpeg".to_string(),
            data: vec![1, 2, 3, 4, 5],
        }),
        case(UVCoordinate { u: 0.5, v: 0.125 }),
        case(MeshFile {
            filename: "a.dae".to_string(),
            data: vec![],
        }),
        case(marker()),
        case(MarkerArray {
            markers: vec![
                marker(),
                Marker {
                    action: Marker::DELETEALL,
                    ..Marker::default()
                },
            ],
        }),
        case(PoseArray {
            header: header(4, "world"),
            poses: vec![
                Pose {
                    position: Point::planar(0.5, -0.75),
                    orientation: Quaternion::default(),
                },
                Pose::default(),
            ],
        }),
        case(Transform {
            translation: Vector3::planar(1.5, -0.5),
            rotation: Quaternion::from_yaw(0.75),
        }),
        case(transform("uav/odom", "uav/base_link")),
        case(maddpg_msgs::tf2_msgs::TFMessage {
            transforms: vec![
                transform("world", "uav/odom"),
                transform("s2/uav/odom", "s2/uav/base_link"),
            ],
        }),
        case(KeyValue {
            key: "steps per second".to_string(),
            value: "3701.5".to_string(),
        }),
        case(diagnostic_status()),
        case(DiagnosticArray {
            header: header(12, ""),
            status: vec![diagnostic_status(), DiagnosticStatus::default()],
        }),
        // Services' requests and responses (Trigger's request is rosidl's placeholder
        // byte, which rclpy does not show as a field: the interop suite calls it instead).
        case(maddpg_msgs::std_srvs::SetBoolRequest { data: true }),
        case(maddpg_msgs::std_srvs::SetBoolResponse {
            success: false,
            message: "refused: the simulation is running".to_string(),
        }),
        case(maddpg_msgs::std_srvs::TriggerResponse {
            success: true,
            message: "episode 3 reset".to_string(),
        }),
        case(StepRequest { steps: 7 }),
        case(StepResponse {
            success: true,
            message: "took 7 steps".to_string(),
            sim_step: 1 << 40,
        }),
    ];
    let services: Vec<&str> = all_services()
        .iter()
        .flat_map(|s| [s.request.type_name, s.response.type_name])
        .collect();
    let mut covered: Vec<&str> = cases
        .iter()
        .map(|c| c.type_name)
        .filter(|t| !services.contains(t))
        .collect();
    covered.sort_unstable();
    covered.dedup();
    let mut all: Vec<&str> = all_messages().iter().map(|m| m.type_name).collect();
    all.sort_unstable();
    assert_eq!(covered, all, "every message type needs a sample");
    cases
}

#[test]
fn every_type_round_trips_through_cdr() {
    for c in cases() {
        (c.from_cdr)(&c.cdr).unwrap_or_else(|e| panic!("{}: {e}", c.type_name));
    }
}

#[test]
fn cdr_layout_is_the_ros_one() {
    // Header "ab": sec, nanosec, then the string with its length counting the NUL.
    let h = Header {
        stamp: Time { sec: 1, nanosec: 2 },
        frame_id: "ab".to_string(),
    };
    assert_eq!(
        encode(&h),
        [
            0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0
        ]
    );
    // A u8 then a u64: 7 bytes of padding (8-byte alignment from the start of the body).
    let o = OtherAgent {
        id: 1,
        ..OtherAgent::default()
    };
    let bytes = encode(&o);
    // id (1) + pad (3) + name length (4) + "\0" (1) + visible (1) + pad to 16 (6) + 6 f64
    assert_eq!(bytes.len(), 4 + 16 + 48);
    // A fixed array has no length prefix: pose (7 f64) then 36 f64.
    assert_eq!(
        encode(&PoseWithCovariance::default()).len(),
        4 + 8 * (7 + 36)
    );
}

#[test]
fn course_actor_weights_stay_well_under_64_kib() {
    let w = actor_weights();
    w.validate().unwrap();
    let size = encode(&w).len();
    println!(
        "PolicyWeights for the ranger_poacher_uav actor [34, 64, 64, 5]: {} params, {size} bytes of CDR (with the 4-byte header)",
        w.params.len()
    );
    assert_eq!(w.params.len(), 6725);
    assert!(size < 32 * 1024, "{size} bytes");
    // The tanh head (2 outputs) is smaller; hidden layers of 96 would still fit.
    let mut big = w.clone();
    big.layer_sizes = vec![34, 96, 96, 5];
    big.params = vec![0.0; PolicyWeights::param_count(&big.layer_sizes)];
    assert!(encode(&big).len() < 64 * 1024);
}

fn python_check_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cdr_check.py")
}

#[test]
fn rclpy_reads_and_writes_the_same_bytes() {
    let Some(venv) = std::env::var_os("JAZZY_VENV").map(PathBuf::from) else {
        println!(
            "NOTICE: JAZZY_VENV is not set: CDR cross-check with rclpy skipped \
             (see msgs/README.md to build maddpg_msgs into a Jazzy venv)"
        );
        return;
    };
    let python = venv.join("bin/python");
    assert!(
        python.is_file(),
        "JAZZY_VENV={} has no bin/python",
        venv.display()
    );
    let dir = std::env::temp_dir().join(format!("maddpg-msgs-cdr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = cases();
    let mut manifest = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        std::fs::write(dir.join(format!("{i}.json")), c.json.to_string()).unwrap();
        std::fs::write(dir.join(format!("{i}.rust.cdr")), &c.cdr).unwrap();
        manifest.push(serde_json::json!({"type": c.type_name, "file": i.to_string()}));
    }
    std::fs::write(
        dir.join("manifest.json"),
        Value::Array(manifest).to_string(),
    )
    .unwrap();
    let home = std::env::var_os("HOME").unwrap_or_else(|| dir.clone().into_os_string());
    let out = Command::new(&python)
        .arg(python_check_script())
        .arg(&dir)
        .env("AMENT_PREFIX_PATH", &venv)
        .env("HOME", home)
        .output()
        .expect("run the venv's python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "cdr_check.py failed:\n{stdout}\n{stderr}"
    );
    let mut problems = Vec::new();
    let mut padding_differences = 0;
    for (i, c) in cases.iter().enumerate() {
        let py_json = std::fs::read_to_string(dir.join(format!("{i}.from_rust.json"))).unwrap();
        if let Err(e) = (c.from_json)(&py_json) {
            problems.push(format!(
                "{}: rclpy decoded our bytes to other values: {e}",
                c.type_name
            ));
        }
        // Fast CDR leaves alignment padding uninitialised, so rclpy's padding bytes are
        // arbitrary. The bytes must have the same length, differ only where ours are
        // padding zeros, and decode (reading every non-padding byte) to our values.
        let py_cdr = std::fs::read(dir.join(format!("{i}.py.cdr"))).unwrap();
        let differing: Vec<usize> = (0..py_cdr.len().min(c.cdr.len()))
            .filter(|&k| py_cdr[k] != c.cdr[k])
            .collect();
        // rclpy may end with the padding up to a multiple of 4 that we leave out.
        let padded = py_cdr.len() == c.cdr.len().next_multiple_of(4);
        if (py_cdr.len() != c.cdr.len() && !padded) || differing.iter().any(|&k| c.cdr[k] != 0) {
            problems.push(format!(
                "{}: rclpy wrote {} bytes, we wrote {}; differences at {differing:?}",
                c.type_name,
                py_cdr.len(),
                c.cdr.len()
            ));
        }
        if let Err(e) = (c.from_cdr)(&py_cdr) {
            problems.push(format!("{}: decoding rclpy's bytes: {e}", c.type_name));
        }
        padding_differences += differing.len();
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(problems.is_empty(), "{problems:#?}");
    println!(
        "rclpy cross-check: {} samples of {} types agree both ways \
         ({padding_differences} bytes differed, all alignment padding)\n{stdout}",
        cases.len(),
        all_messages().len()
    );
}
