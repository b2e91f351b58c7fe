//! What the end-to-end tests share: running the real program and scratch folders.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

/// Runs the built `maddpg` with `args`.
pub fn maddpg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_maddpg"))
        .args(args)
        .output()
        .expect("the maddpg binary runs")
}

/// The arguments of a small in-process training run (a second or two): 20 episodes of
/// 10 steps with updates, for tests that need a trained run folder.
#[allow(dead_code)] // not every test file trains
pub const SMALL_RUN: &[&str] = &[
    "--episodes",
    "20",
    "--max-episode-len",
    "10",
    "--batch-size",
    "16",
    "--save-rate",
    "10",
];

/// Runs `maddpg train --out <out>` with `args`, which must succeed; its output.
#[allow(dead_code)] // not every test file trains
pub fn train(out: &Path, args: &[&str]) -> Output {
    let mut all = vec!["train", "--out", out.to_str().expect("a UTF-8 path")];
    all.extend_from_slice(args);
    let o = maddpg(&all);
    assert!(o.status.success(), "{}", text(&o));
    o
}

/// Kills `child` after `delay_ms` ms unless it has exited by then; whether it killed it.
#[allow(dead_code)] // only the kill tests use it
pub fn kill_after(child: &mut Child, delay_ms: u64) -> bool {
    std::thread::sleep(Duration::from_millis(delay_ms));
    if child.try_wait().unwrap().is_some() {
        return false;
    }
    child.kill().unwrap();
    child.wait().unwrap();
    true
}

/// Standard output then standard error, for assertions and failure messages.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A fresh, empty folder under the temp dir for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maddpg-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Stops a node or launcher as Ctrl-C would (SIGINT), then kills it after 5 s.
#[allow(dead_code)] // only the DDS test binaries stop processes
pub fn interrupt(c: &mut Child) {
    let _ = Command::new("kill")
        .args(["-INT", &c.id().to_string()])
        .status();
    let deadline = Instant::now() + Duration::from_secs(5);
    while Instant::now() < deadline {
        if c.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = c.kill();
    let _ = c.wait();
}

/// `n` moments to kill a process at, each in `0..max_ms` ms, drawn from `KILL_SEED` (or
/// the clock, printed so that a failure can be replayed with it).
#[allow(dead_code)] // only the kill tests use it
pub fn kill_moments(n: usize, max_ms: u64) -> Vec<u64> {
    use rand::{Rng, SeedableRng};
    let seed = std::env::var("KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64)
        });
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let moments: Vec<u64> = (0..n).map(|_| rng.random_range(0..max_ms)).collect();
    eprintln!("kill moments {moments:?} ms (KILL_SEED={seed})");
    moments
}

/// The number just after `prefix` in `text` (`"stopped after "` in `"... stopped after
/// 120 steps"` gives 120), or `None`.
#[allow(dead_code)] // not every test file reads node summaries
pub fn number_after(text: &str, prefix: &str) -> Option<u64> {
    text.split(prefix).nth(1)?.split(' ').next()?.parse().ok()
}

/// The number just before `suffix` in `text` (`" clamped"` in `"..., 7 clamped"` gives 7),
/// or `None`.
#[allow(dead_code)] // not every test file reads node summaries
pub fn number_before(text: &str, suffix: &str) -> Option<u64> {
    let (head, _) = text.split_once(suffix)?;
    head.rsplit(' ').next()?.parse().ok()
}

/// A child process whose standard output and error are gathered as they come, so that a
/// test can wait for the line that says something happened instead of sleeping.
#[allow(dead_code)] // only the DDS test binaries watch processes
pub struct Watched {
    /// The process.
    pub child: Child,
    output: std::sync::Arc<std::sync::Mutex<String>>,
    readers: Vec<std::thread::JoinHandle<()>>,
}

#[allow(dead_code)]
impl Watched {
    /// Starts `cmd` with both outputs piped and read line by line.
    pub fn spawn(cmd: &mut Command) -> Self {
        use std::io::{BufRead, BufReader, Read};
        use std::process::Stdio;
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the process starts");
        let output = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
        let streams: Vec<Box<dyn Read + Send>> = vec![
            Box::new(child.stdout.take().expect("piped")),
            Box::new(child.stderr.take().expect("piped")),
        ];
        let readers = streams
            .into_iter()
            .map(|s| {
                let output = output.clone();
                std::thread::spawn(move || {
                    for line in BufReader::new(s).lines().map_while(Result::ok) {
                        let mut o = output.lock().unwrap_or_else(|p| p.into_inner());
                        o.push_str(&line);
                        o.push('\n');
                    }
                })
            })
            .collect();
        Self {
            child,
            output,
            readers,
        }
    }

    /// Everything it printed so far.
    pub fn text(&self) -> String {
        self.output
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    /// Whether it has printed `needle` so far (looked for in place, not copied out).
    fn printed(&self, needle: &str) -> bool {
        self.output
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .contains(needle)
    }

    /// Waits until it has printed `needle` (panics with its output if that takes longer
    /// than `within`, or if it exits first).
    pub fn wait_for(&mut self, needle: &str, within: Duration) {
        let deadline = Instant::now() + within;
        while !self.printed(needle) {
            if let Ok(Some(s)) = self.child.try_wait() {
                // Its last lines may still be in the pipe.
                std::thread::sleep(Duration::from_millis(200));
                if self.printed(needle) {
                    return;
                }
                panic!("exited ({s}) before printing {needle:?}:\n{}", self.text());
            }
            assert!(
                Instant::now() < deadline,
                "no {needle:?} within {within:?}:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for it to exit, for at most `within` (a deadline only a hung run reaches:
    /// then it is stopped and the test fails with its output); its status and everything
    /// it printed.
    pub fn wait_within(mut self, within: Duration) -> (std::process::ExitStatus, String) {
        let deadline = Instant::now() + within;
        while self.child.try_wait().ok().flatten().is_none() {
            if Instant::now() > deadline {
                interrupt(&mut self.child);
                panic!(
                    "still running after {within:?}, stopped:\n{}",
                    self.wait_within(Duration::from_secs(10)).1
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let status = self.child.wait().expect("the process is waited for");
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
        (status, self.text())
    }

    /// [`Watched::wait_within`] five minutes.
    pub fn wait(self) -> (std::process::ExitStatus, String) {
        self.wait_within(Duration::from_secs(300))
    }

    /// Stops it as Ctrl-C would (see [`interrupt`]); everything it printed.
    pub fn stop(self) -> String {
        self.stop_with_status().1
    }

    /// Stops it as Ctrl-C would; how it exited and everything it printed.
    pub fn stop_with_status(mut self) -> (std::process::ExitStatus, String) {
        interrupt(&mut self.child);
        self.wait()
    }
}

/// A test that fails midway leaves no process behind: one still running is killed.
impl Drop for Watched {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A child process that is killed when the test lets go of it, so that a failing test
/// leaves nothing running; otherwise used as the [`Child`] it holds.
#[allow(dead_code)] // only the DDS test binaries start nodes
pub struct Reaped(pub Child);

impl std::ops::Deref for Reaped {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Reaped {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Reaped {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// A small tmpfs mounted at a folder (root only: the tests using it are ignored for
/// anyone else by build.rs's `not_root`), unmounted when dropped.
#[allow(dead_code)] // not every test file fills a disk
pub struct SmallDisk(pub PathBuf);

#[allow(dead_code)]
impl SmallDisk {
    /// Mounts a tmpfs of `size` (`3300k`) at `dir/mnt`.
    pub fn mount(dir: &Path, size: &str) -> Self {
        let mnt = dir.join("mnt");
        std::fs::create_dir_all(&mnt).unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&mnt)
            .status()
            .is_ok_and(|s| s.success());
        assert!(
            mounted,
            "cannot mount a tmpfs at {}: this test needs root with mount allowed",
            mnt.display()
        );
        Self(mnt)
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}
