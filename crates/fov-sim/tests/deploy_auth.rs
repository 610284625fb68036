//! Who may talk to a robot (`--features deploy`, docs/deploy.md): with every party's links
//! authenticated (`deploy::Auth`, Zenoh's user/password), foreign Zenoh peers without the
//! credentials or with wrong ones, connecting to every party's port and publishing bytes on
//! `command/*` and `measure/*` all through a run, reach no party: the run ends with the swarm's
//! trajectory bit for bit and they hear nothing. Without authentication the same peer connects to
//! every party, hears the run, and its bytes stop it. `fov deploy --auth` passes the file on, and
//! a bad auth file gets a one-line error naming the file and the field.
#![cfg(feature = "deploy")]

mod common;

use common::fov_in;
use fov_core::swarm::Swarm;
use fov_sim::deploy::{Auth, Mode, Net, run_robot, run_world_with};
use fov_sim::scenario::Scenario;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// `count` loopback ports free at the time of asking.
fn free_ports(count: usize) -> Vec<u16> {
    let listeners: Vec<_> = (0..count)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0").unwrap())
        .collect();
    listeners
        .iter()
        .map(|l| l.local_addr().unwrap().port())
        .collect()
}

/// In `dir`: the dictionary `swarm.users` (users `world` and `robots`) and the auth files
/// `world.toml` and `robots.toml` naming it.
fn auth_files(dir: &Path) {
    std::fs::write(
        dir.join("swarm.users"),
        "world:pw-of-the-world-4f1c\nrobots:pw-of-the-robots-9a2e\n",
    )
    .unwrap();
    for (party, pw) in [
        ("world", "pw-of-the-world-4f1c"),
        ("robots", "pw-of-the-robots-9a2e"),
    ] {
        std::fs::write(
            dir.join(format!("{party}.toml")),
            format!("user = \"{party}\"\npassword = \"{pw}\"\ndictionary_file = \"swarm.users\"\n"),
        )
        .unwrap();
    }
}

/// A Zenoh peer that is not one of the swarm's: it connects to every port, with `credentials`
/// (user, password) if given, and until `stop` publishes 7 bytes that are no message of the
/// split on `command/<i>` and `measure/<i>` of every robot every 2 ms, counting the samples it
/// hears from other peers on `fov/<run>/**`.
struct Foreign {
    session: zenoh::Session,
    heard: Arc<AtomicUsize>,
}

impl Foreign {
    fn open(run: &str, ports: &[u16], credentials: Option<(&str, &str)>) -> Self {
        let mut c = zenoh::Config::default();
        let mut set = |k: &str, v: String| c.insert_json5(k, &v).unwrap();
        set("mode", "\"peer\"".into());
        set("scouting/multicast/enabled", "false".into());
        set("listen/endpoints", "[]".into());
        let connect: Vec<String> = ports
            .iter()
            .map(|p| format!("\"tcp/127.0.0.1:{p}\""))
            .collect();
        set("connect/endpoints", format!("[{}]", connect.join(",")));
        if let Some((user, password)) = credentials {
            set("transport/auth/usrpwd/user", format!("{user:?}"));
            set("transport/auth/usrpwd/password", format!("{password:?}"));
        }
        let session = zenoh::open(c).wait().unwrap();
        let heard = Arc::new(AtomicUsize::new(0));
        let h = heard.clone();
        session
            .declare_subscriber(format!("fov/{run}/**"))
            // Not its own samples: only what comes over a link.
            .allowed_origin(zenoh::sample::Locality::Remote)
            .callback(move |_| {
                h.fetch_add(1, Ordering::SeqCst);
            })
            .background()
            .wait()
            .unwrap();
        Foreign { session, heard }
    }

    /// The number of parties it is connected to, once it reaches `want` or after `wait`.
    fn connected(&self, want: usize, wait: Duration) -> usize {
        let t0 = Instant::now();
        loop {
            let k = self.session.info().peers_zid().wait().count();
            if k >= want || t0.elapsed() > wait {
                return k;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn publish_until(&self, run: &str, robots: usize, stop: &AtomicBool) {
        while !stop.load(Ordering::SeqCst) {
            for i in 0..robots {
                for kind in ["command", "measure"] {
                    let key = format!("fov/{run}/{kind}/{i}");
                    let _ = self.session.put(key, vec![0xEE; 7]).wait();
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// What a run of `paper-nominal` with foreign peers gave.
struct Outcome {
    /// The world's poses and the robots' gains, or the first party's error.
    result: Result<Vec<f64>, String>,
    /// The swarm's state after the same steps (poses, gains, ...).
    want: Vec<f64>,
    /// Per foreign peer: the parties it was connected to, the samples it heard.
    foreign: Vec<(usize, usize)>,
}

/// Runs `paper-nominal` for `steps` steps over loopback, every party with `auth` (the world with
/// `world.toml`, the robots with `robots.toml` of `dir`) or none; after the first step (every
/// party then listens) the world opens one foreign peer per entry of `intruders`, waits until
/// each is connected to every party or 3 s have passed, and lets them publish for the rest.
fn run_with_intruders(
    dir: Option<&Path>,
    steps: u64,
    timeout: Duration,
    intruders: &[Option<(&str, &str)>],
) -> Outcome {
    let built = Scenario::builtin("paper-nominal").unwrap().build().unwrap();
    let n = built.graph.robots();
    let run = format!("auth-{}-{}", std::process::id(), dir.is_some());
    let mut net = Net {
        run: run.clone(),
        ports: free_ports(n + 1),
        timeout,
        endpoints: None,
        auth: None,
        robots_per_party: 1,
    };
    let auth = |who: &str| dir.map(|d| Auth::from_file(&d.join(format!("{who}.toml"))).unwrap());
    net.auth = auth("robots");
    let robots: Vec<_> = (0..n)
        .map(|i| {
            let (b, net) = (built.clone(), net.clone());
            std::thread::spawn(move || run_robot(&b, &net, i, steps))
        })
        .collect();
    net.auth = auth("world");
    let stop = Arc::new(AtomicBool::new(false));
    let (report_tx, report_rx) = channel();
    let mut publishers = Vec::new();
    let mut first = true;
    let world = run_world_with(&built, &net, steps, Mode::Lockstep, &mut |_| {
        if std::mem::take(&mut first) {
            for &cred in intruders {
                let cred = cred.map(|(u, p)| (u.to_string(), p.to_string()));
                let (run, ports, stop, tx) = (
                    run.clone(),
                    net.ports.clone(),
                    stop.clone(),
                    report_tx.clone(),
                );
                publishers.push(std::thread::spawn(move || {
                    let cred = cred.as_ref().map(|(u, p)| (u.as_str(), p.as_str()));
                    let f = Foreign::open(&run, &ports, cred);
                    let k = f.connected(ports.len(), Duration::from_secs(3));
                    tx.send(()).unwrap();
                    f.publish_until(&run, ports.len() - 1, &stop);
                    let heard = f.heard.load(Ordering::SeqCst);
                    f.session.close().wait().unwrap();
                    (k, heard)
                }));
            }
            for _ in intruders {
                report_rx.recv().unwrap();
            }
            // Let the bytes fly while the world goes on.
            std::thread::sleep(Duration::from_millis(200));
        }
        Ok(true)
    });
    let mut result = world
        .map(|w| w.world.poses().to_vec())
        .map_err(|e| format!("{e:#}"));
    for r in robots {
        match (r.join().unwrap(), &mut result) {
            (Ok(c), Ok(x)) => x.extend_from_slice(c.gains()),
            (Err(e), Ok(_)) => result = Err(format!("{e:#}")),
            (_, Err(_)) => {}
        }
    }
    stop.store(true, Ordering::SeqCst);
    let foreign = publishers.into_iter().map(|p| p.join().unwrap()).collect();
    let mut swarm = Swarm::new(built.config, built.graph, &built.poses).unwrap();
    for _ in 0..steps {
        swarm.step().unwrap();
    }
    Outcome {
        result,
        want: swarm.state().to_vec(),
        foreign,
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn with_auth_no_foreign_peer_reaches_the_swarm_and_the_run_is_the_swarms_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    auth_files(dir.path());
    let out = run_with_intruders(
        Some(dir.path()),
        300,
        Duration::from_secs(20),
        &[
            None,                                      // no credentials at all
            Some(("robots", "guessed-password")),      // a known user, a wrong password
            Some(("mallory", "pw-of-the-world-4f1c")), // an unknown user, a right password
        ],
    );
    let got = out.result.expect("the authenticated run ends");
    assert!(got.len() >= 18, "the six poses, then the gains");
    assert_eq!(bits(&got), bits(&out.want[..got.len()]));
    let b = Scenario::builtin("paper-nominal").unwrap().build().unwrap();
    assert_ne!(got[0], b.poses[0].x, "the robots moved");
    for (k, (connected, heard)) in out.foreign.iter().enumerate() {
        assert_eq!(*connected, 0, "foreign peer {k} connected to a party");
        assert_eq!(*heard, 0, "foreign peer {k} heard the run");
    }
}

#[test]
fn without_auth_the_same_foreign_peer_connects_and_hears_the_run() {
    // The control of the test above: what keeps the foreign peers out there is the auth.
    // Without it the peer gets a link to every party and hears the run; its bytes, which are
    // no samples, are ignored by the gates (counted as malformed) and change nothing.
    let out = run_with_intruders(None, 300, Duration::from_secs(5), &[None]);
    let (connected, heard) = out.foreign[0];
    assert_eq!(connected, 7, "connected to the world and the six robots");
    assert!(heard > 0);
    let got = out.result.expect("the gates ignore what is no sample");
    assert_eq!(bits(&got), bits(&out.want[..got.len()]));
}

/// A one-line error on stderr with exit status 1, holding every one of `needles`.
fn one_line_error(code: i32, err: &str, needles: &[&str]) {
    assert_eq!(code, 1, "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("warning:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: --auth "), "{err}");
    for n in needles {
        assert!(lines[0].contains(n), "no `{n}` in {err}");
    }
}

#[test]
fn a_bad_auth_file_gets_an_error_naming_the_file_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("ok.users"), "world:s3cret-one\nrobots:s3cret-two\n").unwrap();
    std::fs::write(d.join("bad.users"), "world:s3cret-one\nrobots s3cret-two\n").unwrap();
    std::fs::write(d.join("empty.users"), "\n  \n").unwrap();
    let cases: [(&str, &str, &[&str]); 9] = [
        ("absent.toml", "", &["absent.toml", "cannot read"]),
        (
            "unterminated.toml",
            "user = \"world\npassword = \"s3cret-one\"\n",
            &["unterminated.toml", "not TOML (line 1)"],
        ),
        (
            "nopassword.toml",
            "user = \"world\"\ndictionary_file = \"ok.users\"\n",
            &["nopassword.toml", "missing field `password`"],
        ),
        (
            "typo.toml",
            "user = \"world\"\npasswd = \"s3cret-one\"\ndictionary_file = \"ok.users\"\n",
            &["typo.toml", "unknown field `passwd`"],
        ),
        (
            "number.toml",
            "user = 3\npassword = \"s3cret-one\"\ndictionary_file = \"ok.users\"\n",
            &[
                "number.toml",
                "field `user`",
                "expected a string",
                "found integer 3",
            ],
        ),
        (
            "colon.toml",
            "user = \"wor:ld\"\npassword = \"s3cret-one\"\ndictionary_file = \"ok.users\"\n",
            &[
                "colon.toml",
                "field `user`",
                "without `:`",
                "found `wor:ld`",
            ],
        ),
        (
            "nodict.toml",
            "user = \"world\"\npassword = \"s3cret-one\"\ndictionary_file = \"gone.users\"\n",
            &[
                "nodict.toml",
                "field `dictionary_file`",
                "gone.users",
                "cannot read",
            ],
        ),
        (
            "badline.toml",
            "user = \"world\"\npassword = \"s3cret-one\"\ndictionary_file = \"bad.users\"\n",
            &[
                "field `dictionary_file`",
                "bad.users line 2",
                "expected `user:password`",
            ],
        ),
        (
            "emptydict.toml",
            "user = \"world\"\npassword = \"s3cret-one\"\ndictionary_file = \"empty.users\"\n",
            &["empty.users", "at least one `user:password` line"],
        ),
    ];
    for (file, text, needles) in cases {
        if !text.is_empty() {
            std::fs::write(d.join(file), text).unwrap();
        }
        for cmd in [
            &["world", "paper-nominal", "--ports", "1,2,3,4,5,6,7"][..],
            &[
                "robot",
                "paper-nominal",
                "--id",
                "1",
                "--ports",
                "1,2,3,4,5,6,7",
            ][..],
            &["deploy", "paper-nominal", "--lockstep"][..],
        ] {
            let mut args = cmd.to_vec();
            args.extend(["--auth", file]);
            let (code, _, err) = fov_in(d, &args);
            one_line_error(code, &err, needles);
            assert!(!err.contains("s3cret"), "a password in the error: {err}");
        }
    }
}

#[test]
fn deploy_with_auth_passes_it_on_and_writes_fov_runs_csv_and_says_loopback_is_unauthenticated() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("swarm.users"), "swarm:a-long-random-password\n").unwrap();
    std::fs::write(
        d.join("auth.toml"),
        "user = \"swarm\"\npassword = \"a-long-random-password\"\ndictionary_file = \"swarm.users\"\n",
    )
    .unwrap();
    let (code, toml, err) = fov_in(d, &["show", "paper-nominal"]);
    assert_eq!(code, 0, "{err}");
    let short = toml.replace("t_final_s = 250.0\n", "t_final_s = 1.0\n");
    assert_ne!(short, toml);
    std::fs::write(d.join("short.toml"), short).unwrap();
    let (code, _, err) = fov_in(
        d,
        &[
            "deploy",
            "short.toml",
            "--lockstep",
            "--auth",
            "auth.toml",
            "--csv",
            "A.csv",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = fov_in(d, &["run", "short.toml", "--no-log", "--csv", "B.csv"]);
    assert_eq!(code, 0, "{err}");
    let a = std::fs::read(d.join("A.csv")).unwrap();
    assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 102);
    assert!(a == std::fs::read(d.join("B.csv")).unwrap());
    let (code, help, _) = fov_in(d, &["deploy", "--help"]);
    assert_eq!(code, 0);
    assert!(help.contains("--auth <FILE>"), "{help}");
    assert!(help.contains("unauthenticated"), "{help}");
}

/// Starts `fov ARGS` in `dir`, its output collected.
fn spawn(dir: &Path, args: &[String]) -> std::process::Child {
    std::process::Command::new(env!("CARGO_BIN_EXE_fov"))
        .current_dir(dir)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// docs/deploy.md's two-machine commands on one machine: `fov world --listen ... --auth
/// world.toml` and six `fov robot --listen ... --connect WORLD --auth ROBOT_AUTH`, robot 6 with
/// `robot6_auth`; (the world's status, its stderr).
fn two_machine_commands(dir: &Path, sc: &str, robot6_auth: &str, timeout_s: &str) -> (i32, String) {
    let ports = free_ports(7);
    let ep = |k: usize| format!("tcp/127.0.0.1:{}", ports[k]);
    let common = |auth: &str| -> Vec<String> {
        ["--auth", auth, "--run", "lab", "--timeout-s", timeout_s]
            .map(String::from)
            .to_vec()
    };
    let mut world: Vec<String> = ["world", sc, "--listen", &ep(0), "--csv", "A.csv"]
        .map(String::from)
        .to_vec();
    world.extend(common("world.toml"));
    let world = spawn(dir, &world);
    let robots: Vec<_> = (1..=6)
        .map(|i| {
            let id = i.to_string();
            let mut args: Vec<String> = ["robot", sc, "--id", &id, "--listen", &ep(i)]
                .map(String::from)
                .to_vec();
            args.extend(["--connect".to_string(), ep(0)]);
            args.extend(common(if i == 6 { robot6_auth } else { "robots.toml" }));
            spawn(dir, &args)
        })
        .collect();
    let out = world.wait_with_output().unwrap();
    for mut r in robots {
        if out.status.success() {
            assert!(r.wait().unwrap().success());
        } else {
            let _ = r.kill();
            let _ = r.wait();
        }
    }
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn the_two_machine_commands_run_with_auth_and_keep_out_a_robot_with_a_wrong_password() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    auth_files(d);
    std::fs::write(
        d.join("wrong.toml"),
        "user = \"robots\"\npassword = \"not-the-password\"\ndictionary_file = \"swarm.users\"\n",
    )
    .unwrap();
    let (code, toml, err) = fov_in(d, &["show", "paper-nominal"]);
    assert_eq!(code, 0, "{err}");
    let short = toml.replace("t_final_s = 250.0\n", "t_final_s = 0.5\n");
    std::fs::write(d.join("short.toml"), short).unwrap();
    let (code, err) = two_machine_commands(d, "short.toml", "robots.toml", "20");
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = fov_in(d, &["run", "short.toml", "--no-log", "--csv", "B.csv"]);
    assert_eq!(code, 0, "{err}");
    let a = std::fs::read(d.join("A.csv")).unwrap();
    assert_eq!(a.iter().filter(|&&c| c == b'\n').count(), 52);
    assert!(a == std::fs::read(d.join("B.csv")).unwrap());
    // Robot 6 with a wrong password gets no link: the world never hears it.
    let (code, err) = two_machine_commands(d, "short.toml", "wrong.toml", "3");
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("start-up timeout") && err.contains("robot 6"),
        "{err}"
    );
}
