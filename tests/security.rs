//! SROS2 (DDS Security) end to end: the real `maddpg` program makes a keystore, a
//! secured graph trains, an outsider without an identity gets nothing, and bad files or
//! permissions stop a node at start. Run inside `../shared/tools/isolated-net` (CI does).

mod common;

use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;

use common::{Reaped, interrupt, scratch, text};

/// One graph at a time: each is several processes on a 2-core machine.
static GRAPH: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    GRAPH.lock().unwrap_or_else(|p| p.into_inner())
}

fn maddpg(domain: u16) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_maddpg"));
    c.env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("ROS_LOCALHOST_ONLY")
        .env_remove("ROS_SECURITY_ENABLE")
        .env_remove("ROS_SECURITY_ENCLAVE_OVERRIDE");
    c
}

/// `maddpg` with `args` run secured (Enforce) from `keystore`.
fn secured(domain: u16, keystore: &Path, args: &[&str]) -> Output {
    maddpg(domain)
        .env("ROS_SECURITY_ENABLE", "true")
        .env("ROS_SECURITY_STRATEGY", "Enforce")
        .env("ROS_SECURITY_KEYSTORE", keystore)
        .args(args)
        .output()
        .expect("the maddpg binary runs")
}

fn files(dir: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    out.sort();
    out
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_secured_launch_trains_its_run_folder_as_without_security_and_an_outsider_gets_nothing() {
    let _g = lock();
    let dir = scratch("secure-launch");
    let keystore = dir.join("keystore");
    // An unsecured policy for one of the agents, on the same domain all along.
    let outsider_log = dir.join("outsider.log");
    let mut outsider = Reaped(
        maddpg(160)
            .args(["node", "policy", "--ros-args", "-r", "__ns:=/ranger"])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&outsider_log).unwrap())
            .spawn()
            .unwrap(),
    );
    let run = dir.join("secured");
    let o = maddpg(160)
        .args(["launch", "--episodes", "100", "--keystore", path(&keystore)])
        .args(["--out", path(&run)])
        .output()
        .unwrap();
    let log = text(&o);
    assert!(o.status.success(), "{log}");
    assert!(log.contains("made 5 enclave(s)"), "{log}");
    for key in [
        keystore.join("private/identity_ca.key.pem"),
        keystore.join("enclaves/maddpg/trainer/key.pem"),
    ] {
        assert_eq!(std::fs::metadata(&key).unwrap().mode() & 0o777, 0o600);
    }
    assert!(
        log.contains("[/trainer] finished after 100 episodes"),
        "{log}"
    );
    interrupt(&mut outsider);
    let outsider_said = std::fs::read_to_string(&outsider_log).unwrap();
    assert!(
        outsider_said.contains("stopped: 0 commands (0 repeated), 0 weight messages"),
        "the unsecured policy got weights or observations from the secured graph:\n{outsider_said}"
    );
    let plain = dir.join("plain");
    let o = maddpg(161)
        .args(["launch", "--episodes", "100", "--out", path(&plain)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(files(&run), files(&plain));
    assert_eq!(files(&run.join("policy")), files(&plain.join("policy")));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn tampered_permissions_stop_a_node_at_start_naming_the_file() {
    let dir = scratch("secure-tampered");
    let keystore = dir.join("keystore");
    let o = maddpg(162)
        .args(["security", "create-graph", path(&keystore)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let p7s = keystore.join("enclaves/maddpg/trainer/permissions.p7s");
    let signed = std::fs::read_to_string(&p7s).unwrap();
    std::fs::write(
        &p7s,
        signed.replace("rt/maddpg/training_status", "rt/maddpg/training_statu5"),
    )
    .unwrap();
    let o = secured(
        162,
        &keystore,
        &[
            "node",
            "trainer",
            "--ros-args",
            "--enclave",
            "/maddpg/trainer",
        ],
    );
    let said = text(&o);
    assert_eq!(o.status.code(), Some(2), "{said}");
    assert!(
        said.contains("permissions.p7s") && said.contains("does not verify"),
        "{said}"
    );
    // A launch refuses the keystore before starting anything.
    let o = maddpg(162)
        .args(["launch", "--episodes", "10", "--keystore", path(&keystore)])
        .args(["--out", path(&dir.join("run"))])
        .output()
        .unwrap();
    let said = text(&o);
    assert!(
        !o.status.success() && said.contains("permissions.p7s"),
        "{said}"
    );
    assert!(!dir.join("run").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_policy_enclave_cannot_publish_another_agents_commands() {
    let dir = scratch("secure-permissions");
    let keystore = dir.join("keystore");
    let o = maddpg(163)
        .args(["security", "create-graph", path(&keystore)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // The ranger's policy with its commands remapped onto the poacher's.
    let o = secured(
        163,
        &keystore,
        &[
            "node",
            "policy",
            "--ros-args",
            "-r",
            "__ns:=/ranger",
            "-r",
            "/ranger/cmd_vel:=/poacher/cmd_vel",
            "--enclave",
            "/maddpg/ranger/policy",
            "-p",
            "inputs:=observation",
        ],
    );
    let said = text(&o);
    assert!(!o.status.success(), "{said}");
    assert!(
        said.contains("not allowed by security") && said.contains("rt/poacher/cmd_vel"),
        "{said}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
