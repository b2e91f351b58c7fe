//! Decides at build time which end-to-end tests can run here, so that `cargo test` shows
//! the others as ignored, with the command that runs them, instead of passing them
//! silently. libtest has no run-time skip; a `cfg` from here is how a test says so.
//!
//! - `no_jazzy`: `JAZZY_VENV` (a ROS 2 Jazzy venv, `scripts/jazzy-venv`) is not set, so
//!   the rclpy interop suite (`tests/interop.rs`) and the onnxruntime check of the ONNX
//!   models (`tests/onnx.rs`) cannot run.
//! - `no_numpy`: neither that venv's Python nor `python3` imports numpy, so the numpy
//!   policy example (`tests/policy_example.rs`) cannot run.
//! - `not_root`: the build does not run as root, so the full-disk test (`tests/cli.rs`),
//!   which mounts a small tmpfs, cannot run.
//! - `no_tcpdump`: no `tcpdump` here, or not root, so the capture of a secured graph's
//!   traffic (`tests/security.rs`) cannot run.
//! - `no_fastdds`: no Fast DDS headers (Debian's `libfastrtps-dev`, `libfastcdr-dev`) or
//!   no `g++`, so the secured Fast DDS peer (`tests/security.rs`, `tests/fastdds/`)
//!   cannot be built.
//! - `no_cyclone`: no Cyclone DDS with its security plugins (Debian's `cyclonedds-dev`,
//!   `cyclonedds-tools`: `idlc` and `libddsc`), so the secured peer of another vendor
//!   (`tests/security.rs`, `tests/cyclone/`) cannot be built.
//!
//! Under `CI` neither is ever set: there a missing venv or numpy fails the tests that
//! need them instead of skipping them.

use std::path::PathBuf;
use std::process::Command;

fn imports_numpy(python: &PathBuf) -> bool {
    Command::new(python)
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn main() {
    println!("cargo::rustc-check-cfg=cfg(no_jazzy)");
    println!("cargo::rustc-check-cfg=cfg(no_numpy)");
    println!("cargo::rustc-check-cfg=cfg(not_root)");
    println!("cargo::rustc-check-cfg=cfg(no_tcpdump)");
    println!("cargo::rustc-check-cfg=cfg(no_cyclone)");
    println!("cargo::rustc-check-cfg=cfg(no_fastdds)");
    println!("cargo::rerun-if-env-changed=JAZZY_VENV");
    println!("cargo::rerun-if-env-changed=CI");
    println!("cargo::rerun-if-changed=build.rs");
    // Where Debian's libddsc0debian keeps Cyclone DDS's security plugins (its
    // multiarch folder), for the Cyclone peer's test.
    let arch = std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_else(|_| "x86_64".into());
    let cyclone_plugins = format!("/usr/lib/{arch}-linux-gnu/libddsc0debian");
    println!("cargo::rustc-env=CYCLONE_PLUGINS={cyclone_plugins}");
    if std::env::var_os("CI").is_some() {
        return;
    }
    let venv = std::env::var_os("JAZZY_VENV").map(PathBuf::from);
    if venv.is_none() {
        println!("cargo::rustc-cfg=no_jazzy");
    }
    let mut pythons: Vec<PathBuf> = venv.iter().map(|v| v.join("bin/python")).collect();
    pythons.push(PathBuf::from("python3"));
    if !pythons.iter().any(imports_numpy) {
        println!("cargo::rustc-cfg=no_numpy");
    }
    let uid = Command::new("id").arg("-u").output();
    let root = uid.is_ok_and(|o| o.stdout.trim_ascii() == b"0");
    if !root {
        println!("cargo::rustc-cfg=not_root");
    }
    let tcpdump = Command::new("tcpdump")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !(root && tcpdump) {
        println!("cargo::rustc-cfg=no_tcpdump");
    }
    let idlc = Command::new("idlc")
        .arg("-v")
        .output()
        .is_ok_and(|o| o.status.success());
    if !(idlc && std::path::Path::new(&cyclone_plugins).is_dir()) {
        println!("cargo::rustc-cfg=no_cyclone");
    }
    let gxx = Command::new("g++")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !(gxx
        && std::path::Path::new("/usr/include/fastdds/dds/domain/DomainParticipant.hpp").is_file())
    {
        println!("cargo::rustc-cfg=no_fastdds");
    }
}
