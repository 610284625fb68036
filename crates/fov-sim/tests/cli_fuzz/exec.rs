//! Running the `fov` binary under a memory limit and a wall-clock limit

use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The address-space limit of every case (`ulimit -v`, in KiB): about 1 GB, ten times what
/// any small case needs, so that an input that makes the command allocate without bound is
/// caught as an allocation failure instead of filling the machine.
pub(crate) const MEMORY_LIMIT_KIB: u64 = 1_000_000;

/// How a case ended.
#[derive(Debug)]
pub(crate) struct Ended {
    /// The exit status; `None` when the process was killed (by the wall-clock limit or a signal).
    pub(crate) code: Option<i32>,
    /// The signal that ended the process, if one did.
    pub(crate) signal: Option<i32>,
    pub(crate) stdout: Vec<u8>,
    pub(crate) stderr: Vec<u8>,
    /// The wall-clock limit was reached and the process killed.
    pub(crate) timed_out: bool,
    /// From the start to the end of the process.
    pub(crate) elapsed: Duration,
}

/// `fov ARGS` in `dir` with `env`, through `sh -c 'ulimit -v N; exec "$0" "$@"'`, standard input
/// closed (`/dev/null`), standard output and error captured.
pub(crate) fn spawn(dir: &Path, args: &[String], env: &[(String, String)]) -> Child {
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(format!(
            "ulimit -v {MEMORY_LIMIT_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_fov"))
        .args(args)
        .current_dir(dir)
        .env_remove("RUST_BACKTRACE")
        .env_remove("FOV_MAX_INPUT_BYTES")
        .env_remove("FOV_INPUT_TIMEOUT_S")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().expect("sh and the fov binary start")
}

fn reader(pipe: Option<impl Read + Send + 'static>) -> std::thread::JoinHandle<Vec<u8>> {
    std::thread::spawn(move || {
        let mut buf = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut buf);
        }
        buf
    })
}

/// Waits for `child` until `limit` after `started`; kills it at the limit.
pub(crate) fn wait(mut child: Child, started: Instant, limit: Duration) -> Ended {
    let out = reader(child.stdout.take());
    let err = reader(child.stderr.take());
    let mut timed_out = false;
    let status: ExitStatus = loop {
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) if started.elapsed() > limit => {
                timed_out = true;
                let _ = child.kill();
                break child.wait().expect("a killed child is reaped");
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(2)),
            Err(e) => panic!("cannot wait for fov: {e}"),
        }
    };
    let elapsed = started.elapsed();
    use std::os::unix::process::ExitStatusExt;
    Ended {
        code: status.code(),
        signal: status.signal(),
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
        timed_out,
        elapsed,
    }
}

/// Runs one command to its end (or the limit).
pub(crate) fn run(dir: &Path, args: &[String], env: &[(String, String)], limit: Duration) -> Ended {
    let started = Instant::now();
    wait(spawn(dir, args, env), started, limit)
}

/// Sends `signal` (`INT`, `TERM`, `HUP`) to the process `pid`.
pub(crate) fn kill(pid: u32, signal: &str) {
    // The process may have ended already (`kill` then fails): the caller judges its status.
    let _ = Command::new("kill")
        .args([format!("-{signal}"), pid.to_string()])
        .stderr(Stdio::null())
        .status();
}
