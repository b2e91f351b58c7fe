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

/// `maddpg security create-graph keystore`, which must succeed.
fn create_graph(domain: u16, keystore: &Path) {
    let o = maddpg(domain)
        .args(["security", "create-graph", path(keystore)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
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
    let outsider = |domain: u16, log: &Path| {
        Reaped(
            maddpg(domain)
                .args(["node", "policy", "--ros-args", "-r", "__ns:=/ranger"])
                .stdout(Stdio::null())
                .stderr(std::fs::File::create(log).unwrap())
                .spawn()
                .unwrap(),
        )
    };
    let outsider_log = dir.join("outsider.log");
    let mut intruder = outsider(160, &outsider_log);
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
    interrupt(&mut intruder);
    let outsider_said = std::fs::read_to_string(&outsider_log).unwrap();
    assert!(
        outsider_said.contains("stopped: 0 commands (0 repeated), 0 weight messages"),
        "the unsecured policy got weights or observations from the secured graph:\n{outsider_said}"
    );
    // The same without security: the same files, and the same outsider gets the weights
    // (so the check above could fail).
    let plain = dir.join("plain");
    let control_log = dir.join("control.log");
    let mut control = outsider(161, &control_log);
    let o = maddpg(161)
        .args(["launch", "--episodes", "100", "--out", path(&plain)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    interrupt(&mut control);
    let control_said = std::fs::read_to_string(&control_log).unwrap();
    assert!(
        control_said.contains("first weights"),
        "an unsecured policy beside an unsecured graph got no weights:\n{control_said}"
    );
    assert_eq!(files(&run), files(&plain));
    assert_eq!(files(&run.join("policy")), files(&plain.join("policy")));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn tampered_permissions_or_another_cas_identity_stop_a_node_at_start_naming_the_file() {
    let dir = scratch("secure-tampered");
    let keystore = dir.join("keystore");
    create_graph(162, &keystore);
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
    // The policy's identity issued by another keystore's CA.
    let other = dir.join("other");
    create_graph(162, &other);
    let policy = keystore.join("enclaves/maddpg/ranger/policy");
    for f in ["cert.pem", "key.pem"] {
        std::fs::copy(
            other.join("enclaves/maddpg/ranger/policy").join(f),
            policy.join(f),
        )
        .unwrap();
    }
    let o = secured(
        162,
        &keystore,
        &[
            "node",
            "policy",
            "--ros-args",
            "-r",
            "__ns:=/ranger",
            "--enclave",
            "/maddpg/ranger/policy",
        ],
    );
    let said = text(&o);
    assert_eq!(o.status.code(), Some(2), "{said}");
    assert!(
        said.contains("cert.pem") && said.contains("another CA"),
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
fn a_policy_enclave_cannot_publish_another_agents_commands_or_weights() {
    let dir = scratch("secure-permissions");
    let keystore = dir.join("keystore");
    create_graph(163, &keystore);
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
    // The same identity writing on a weights topic (what it writes does not matter:
    // permissions go by the topic's name).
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
            "/ranger/cmd_vel:=/uav/policy_weights",
            "--enclave",
            "/maddpg/ranger/policy",
            "-p",
            "inputs:=observation",
        ],
    );
    let said = text(&o);
    assert!(!o.status.success(), "{said}");
    assert!(
        said.contains("not allowed by security") && said.contains("rt/uav/policy_weights"),
        "{said}"
    );
    // Its own topics it may use: unremapped, it starts (and waits for a simulator).
    let mut own = common::Watched::spawn(
        maddpg(163)
            .env("ROS_SECURITY_ENABLE", "true")
            .env("ROS_SECURITY_STRATEGY", "Enforce")
            .env("ROS_SECURITY_KEYSTORE", &keystore)
            .args(["node", "policy", "--ros-args", "-r", "__ns:=/ranger"])
            .args([
                "--enclave",
                "/maddpg/ranger/policy",
                "-p",
                "inputs:=observation",
            ]),
    );
    own.wait_for("driving ranger", std::time::Duration::from_secs(60));
    interrupt(&mut own.child);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// How often `needle` occurs in `haystack`.
fn occurrences(haystack: &[u8], needle: &[u8]) -> usize {
    haystack
        .windows(needle.len())
        .filter(|w| *w == needle)
        .count()
}

/// The UDP payloads of a pcap capture of `lo` (Ethernet link type, IPv4).
fn udp_payloads(pcap: &[u8]) -> Vec<&[u8]> {
    let u32_at = |i: usize| u32::from_le_bytes([pcap[i], pcap[i + 1], pcap[i + 2], pcap[i + 3]]);
    assert_eq!(u32_at(0), 0xa1b2_c3d4, "not a little-endian pcap file");
    let mut out = Vec::new();
    let mut i = 24;
    while i + 16 <= pcap.len() {
        let len = u32_at(i + 8) as usize;
        let Some(frame) = pcap.get(i + 16..i + 16 + len) else {
            break;
        };
        i += 16 + len;
        // Ethernet (14 bytes), IPv4 (its header length), UDP (8 bytes).
        let Some(ip) = frame.get(14..) else { continue };
        if ip.len() < 20 || ip[0] >> 4 != 4 || ip[9] != 17 {
            continue;
        }
        if let Some(udp) = ip.get(usize::from(ip[0] & 0x0f) * 4 + 8..) {
            out.push(udp);
        }
    }
    out
}

/// The plaintext RTPS DATA submessages in a capture: each one's writer entity id and
/// body. Each datagram is `RTPS` and a 20-byte header, then submessages (RTPS 2.5, 9.4),
/// each a 4-byte header (id, flags with the endianness bit, length). Encrypted
/// submessages (SEC_BODY) are not DATA, so they are not in the list.
fn plaintext_data(pcap: &[u8]) -> Vec<([u8; 4], &[u8])> {
    const DATA: u8 = 0x15;
    let mut out = Vec::new();
    for datagram in udp_payloads(pcap)
        .into_iter()
        .filter(|d| d.starts_with(b"RTPS"))
    {
        let mut i = 20;
        while i + 4 <= datagram.len() {
            let (id, flags) = (datagram[i], datagram[i + 1]);
            let len_bytes = [datagram[i + 2], datagram[i + 3]];
            let len = if flags & 1 == 1 {
                u16::from_le_bytes(len_bytes)
            } else {
                u16::from_be_bytes(len_bytes)
            } as usize;
            let Some(body) = datagram.get(i + 4..i + 4 + len) else {
                break;
            };
            if id == DATA && body.len() >= 12 {
                out.push(([body[8], body[9], body[10], body[11]], body));
            }
            if len == 0 {
                break;
            }
            i += 4 + len;
        }
    }
    out
}

/// RustDDS's DCPSTopic writer (ENTITYID_SEDP_BUILTIN_TOPIC_WRITER), which DDS Security
/// does not protect: it names topics and types, never data.
const DCPS_TOPIC_WRITER: [u8; 4] = [0, 0, 2, 0xc2];
/// The authentication handshake's writer (ENTITYID_P2P_BUILTIN_PARTICIPANT_STATELESS_WRITER):
/// DDS Security sends each participant's certificate and permissions document in the
/// clear there, and the permissions name the topics it may use.
const HANDSHAKE_WRITER: [u8; 4] = [0, 2, 1, 0xc3];
/// The plain SEDP writers of publications and subscriptions (a secured participant
/// announces its endpoints on the secure ones, 0xff0003c2 and 0xff0004c2, encrypted).
const SEDP_WRITERS: [[u8; 4]; 2] = [[0, 0, 3, 0xc2], [0, 0, 4, 0xc2]];

/// The UDP traffic on this namespace's loopback while `maddpg launch` runs with `args`:
/// the capture file's bytes.
fn captured_launch(domain: u16, dir: &Path, name: &str, args: &[&str]) -> Vec<u8> {
    let pcap = dir.join(format!("{name}.pcap"));
    let mut tcpdump = common::Watched::spawn(
        Command::new("tcpdump")
            .args(["-i", "lo", "-U", "-n", "-s", "0", "-w"])
            .arg(&pcap)
            .arg("udp"),
    );
    tcpdump.wait_for("listening on lo", std::time::Duration::from_secs(60));
    let o = maddpg(domain)
        .args(["launch", "--episodes", "100", "--worlds", "1"])
        .args(["--out", path(&dir.join(name))])
        .args(args)
        .output()
        .unwrap();
    interrupt(&mut tcpdump.child);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::read(&pcap).unwrap()
}

#[test]
#[cfg_attr(
    no_tcpdump,
    ignore = "needs tcpdump and root (.ci/run installs it): sudo apt-get install tcpdump"
)]
fn on_the_wire_a_secured_graphs_observations_and_endpoints_are_not_plaintext() {
    let _g = lock();
    let dir = scratch("secure-wire");
    // Every observation names its game (`scenario`); endpoint discovery names the topics.
    let game: &[u8] = b"ranger_poacher_uav";
    let topic: &[u8] = b"rt/ranger/observation";
    let plain = captured_launch(164, &dir, "plain", &[]);
    let plain_data = plaintext_data(&plain);
    assert!(
        occurrences(&plain, game) > 100,
        "the unsecured capture lacks the observations' plaintext: the check could not fail"
    );
    assert!(
        plain_data
            .iter()
            .any(|(w, body)| SEDP_WRITERS.contains(w) && occurrences(body, topic) > 0),
        "the unsecured capture lacks the endpoints' discovery"
    );
    let keystore = dir.join("keystore");
    let secured = captured_launch(164, &dir, "secured", &["--keystore", path(&keystore)]);
    // The same amount of RTPS traffic went by...
    let datagrams = occurrences(&secured, b"RTPS");
    assert!(
        datagrams > occurrences(&plain, b"RTPS") / 2,
        "{datagrams} RTPS datagrams captured"
    );
    // ...but no observation is readable, and no endpoint's topic is announced in the clear.
    assert_eq!(occurrences(&secured, game), 0, "observations readable");
    // Topic names go by in the clear only in the handshake (the permissions document, as
    // the DDS Security specification has it) and on RustDDS's DCPSTopic writer (a known
    // limit, docs/upstream-security.md); what the plain SEDP writers still send (a
    // secured participant's disposals) names none.
    let data = plaintext_data(&secured);
    let named: Vec<[u8; 4]> = data
        .iter()
        .filter(|(_, body)| occurrences(body, b"rt/") > 0)
        .map(|(w, _)| *w)
        .collect();
    assert!(
        named
            .iter()
            .all(|w| *w == DCPS_TOPIC_WRITER || *w == HANDSHAKE_WRITER),
        "topic names from writers {named:02x?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[cfg_attr(
    no_fastdds,
    ignore = "needs Fast DDS headers and g++ (.ci/run installs them): sudo apt-get install g++ libfastrtps-dev libfastcdr-dev"
)]
fn a_fast_dds_peer_with_an_enclave_of_ours_reads_a_secured_nodes_rosout() {
    let dir = scratch("secure-fastdds");
    // The peer, built against Debian's Fast DDS 2.9 (its DDS Security built in).
    let peer = dir.join("rosout_peer");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fastdds/rosout_peer.cpp");
    std::fs::create_dir_all(&dir).unwrap();
    let gxx = Command::new("g++")
        .args(["-O1", "-std=c++17", "-o"])
        .arg(&peer)
        .arg(src)
        .args(["-lfastrtps", "-lfastcdr"])
        .output()
        .unwrap();
    assert!(gxx.status.success(), "{}", text(&gxx));
    let keystore = dir.join("keystore");
    for args in [
        vec!["security", "create-graph", path(&keystore)],
        vec![
            "security",
            "create-enclave",
            path(&keystore),
            "/maddpg/fastdds_peer",
            "--subscribe",
            "rt/rosout",
        ],
    ] {
        let o = maddpg(166).args(&args).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    let mut fastdds = common::Watched::spawn(
        Command::new(&peer)
            .arg(keystore.join("enclaves/maddpg/fastdds_peer"))
            .args(["166", "300"]),
    );
    fastdds.wait_for("ready", std::time::Duration::from_secs(60));
    // A secured simulator alone: it logs that it waits for its policy nodes.
    let mut node = common::Watched::spawn(
        maddpg(166)
            .env("ROS_SECURITY_ENABLE", "true")
            .env("ROS_SECURITY_STRATEGY", "Enforce")
            .env("ROS_SECURITY_KEYSTORE", &keystore)
            .args([
                "node",
                "simulator",
                "--ros-args",
                "--enclave",
                "/maddpg/simulator",
            ]),
    );
    // Authenticated, keys exchanged, the line decrypted and read by the other vendor.
    fastdds.wait_for(
        "simulator: waiting for",
        std::time::Duration::from_secs(120),
    );
    interrupt(&mut node.child);
    interrupt(&mut fastdds.child);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[cfg_attr(
    no_cyclone,
    ignore = "needs Cyclone DDS with its security plugins (.ci/run installs them): sudo apt-get install cyclonedds-dev cyclonedds-tools libddsc0debian"
)]
fn a_cyclone_dds_peer_and_our_node_fail_the_security_handshake_where_the_readme_says() {
    let dir = scratch("secure-cyclone");
    // The peer, built from Debian's Cyclone DDS 0.10 (idlc for the Clock type).
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cyclone");
    let idlc = Command::new("idlc")
        .arg("-o")
        .arg(&dir)
        .arg(src.join("Clock.idl"))
        .output()
        .unwrap();
    assert!(idlc.status.success(), "{}", text(&idlc));
    let peer = dir.join("clock_peer");
    let gcc = Command::new("gcc")
        .args(["-O1", "-Wall", "-I"])
        .arg(&dir)
        .arg("-o")
        .arg(&peer)
        .arg(src.join("clock_peer.c"))
        .arg(dir.join("Clock.c"))
        .arg("-lddsc")
        .output()
        .unwrap();
    assert!(gcc.status.success(), "{}", text(&gcc));
    let keystore = dir.join("keystore");
    for args in [
        vec!["security", "create-graph", path(&keystore)],
        vec![
            "security",
            "create-enclave",
            path(&keystore),
            "/maddpg/cyclone_peer",
        ],
    ] {
        let o = maddpg(165).args(&args).output().unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    let mut cyclone = common::Watched::spawn(
        Command::new(&peer)
            .arg(keystore.join("enclaves/maddpg/cyclone_peer"))
            .args([CYCLONE_PLUGINS, "165", "120"]),
    );
    cyclone.wait_for("ready", std::time::Duration::from_secs(60));
    let mut node = common::Watched::spawn(
        maddpg(165)
            .env("ROS_SECURITY_ENABLE", "true")
            .env("ROS_SECURITY_STRATEGY", "Enforce")
            .env("ROS_SECURITY_KEYSTORE", &keystore)
            .env("MADDPG_DDS_LOG", "info")
            .args(["node", "policy", "--ros-args", "-r", "__ns:=/ranger"])
            .args(["--enclave", "/maddpg/ranger/policy"]),
    );
    // Which side asks first depends on the participants' GUIDs: either way the
    // handshake breaks at the step docs/upstream-security.md names.
    let refused_request =
        r#"Unexpected c_kagree_algo in handshake request: b"ECDH+prime256v1-CEUM\0""#;
    let refused_reply = "Validating handshake reply message failed";
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let said = loop {
        let said = node.text();
        if said.contains(refused_request) || said.contains(refused_reply) {
            break said;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no handshake with the Cyclone peer within 120 s:\n{said}\n{}",
            cyclone.text()
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    assert!(
        !said.contains("Authenticated successfully"),
        "the handshake with Cyclone DDS succeeded: update the README's Security section and this test\n{said}"
    );
    interrupt(&mut node.child);
    interrupt(&mut cyclone.child);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Where Debian's libddsc0debian keeps Cyclone DDS's security plugins (build.rs).
const CYCLONE_PLUGINS: &str = env!("CYCLONE_PLUGINS");
