//! `wtw-go1`: LCM tools for the Walk These Ways Go1 bridge, and the runner that flies the core
//! controller through the unmodified `lcm_position` bridge.

use clap::{value_parser, Arg, ArgAction, ArgMatches, Command as Cli};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};
use wtw_hal_go1::lcm::eventlog::{now_utime, LogReader, LogWriter};
use wtw_hal_go1::lcm::json::{bridge_message_from_json, bridge_message_to_json};
use wtw_hal_go1::lcm::transport::Lcm;
use wtw_hal_go1::lcm::url::UdpmUrl;
use wtw_hal_go1::lcm::{BridgeMessage, BridgeType};

mod doctor;

fn url_arg() -> Arg {
    Arg::new("url")
        .long("url")
        .value_name("URL")
        .help("LCM URL [default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=255 as the Python deploy]")
}

fn cli() -> Cli {
    let seconds = || {
        Arg::new("seconds")
            .long("seconds")
            .value_name("S")
            .value_parser(value_parser!(f64))
            .help("stop after S seconds")
    };
    let count = || {
        Arg::new("count")
            .long("count")
            .value_name("N")
            .value_parser(value_parser!(u64))
            .help("stop after N messages")
    };
    Cli::new("wtw-go1")
        .about("LCM tools for the Walk These Ways Go1 bridge (lcm_position), and the wtw runner")
        .subcommand_required(true)
        .subcommand(
            Cli::new("echo").allow_negative_numbers(true)
                .about("Print each message on a channel as one JSON line (field names as in the .lcm types)")
                .arg(Arg::new("channel").long("channel").required(true).value_name("C"))
                .arg(count())
                .arg(seconds())
                .arg(url_arg())
                .arg(Arg::new("meta").long("meta").action(ArgAction::SetTrue).help("wrap as {channel, seqno, type, fields}")),
        )
        .subcommand(
            Cli::new("send").allow_negative_numbers(true)
                .about("Publish one message; its type follows from the channel; omitted fields are 0")
                .arg(Arg::new("channel").long("channel").required(true).value_name("C"))
                .arg(Arg::new("json").long("json").required(true).value_name("JSON"))
                .arg(url_arg()),
        )
        .subcommand(
            Cli::new("record").allow_negative_numbers(true)
                .about("Record LCM traffic to a log in lcm-logger's format")
                .arg(Arg::new("output").required(true).value_name("FILE"))
                .arg(Arg::new("channels").long("channels").value_name("A,B").help("only these channels"))
                .arg(count())
                .arg(seconds())
                .arg(url_arg()),
        )
        .subcommand(
            Cli::new("replay").allow_negative_numbers(true)
                .about("Publish a log's events with their recorded timing")
                .arg(Arg::new("input").required(true).value_name("FILE"))
                .arg(Arg::new("speed").long("speed").value_name("X").default_value("1.0").value_parser(value_parser!(f64)))
                .arg(Arg::new("channels").long("channels").value_name("A,B").help("only these channels"))
                .arg(url_arg()),
        )
        .subcommand(
            Cli::new("doctor").allow_negative_numbers(true)
                .about("Check what most often breaks LCM deployments, with a verdict per check")
                .arg(seconds().default_value("2"))
                .arg(url_arg()),
        )
        .subcommand(
            Cli::new("sequences").allow_negative_numbers(true)
                .about("List the built-in behaviour sequences of `run --sequence` (each read and checked)"),
        )
        .subcommand(
            Cli::new("run").allow_negative_numbers(true)
                .about("Run the WTW controller at 50 Hz against the bridge (RC: R2 calibrate/start/pause, L2 log, L1/R1 modes, A/B/X/Y gaits)")
                .arg(Arg::new("policy").long("policy").required(true).value_name("FILE")
                    .help("`default` (the embedded trained policy) or body weights (safetensors, blob or TorchScript); may also hold adaptation.* tensors"))
                .arg(Arg::new("adaptation").long("adaptation").value_name("FILE").help("adaptation-module weights, if not in --policy"))
                .arg(url_arg())
                .arg(seconds())
                .arg(Arg::new("max-ticks").long("max-ticks").value_name("N").value_parser(value_parser!(u64)))
                .arg(Arg::new("log").long("log").value_name("FILE").help("log every bridge message and every target sent (LCM log)"))
                .arg(Arg::new("log-dir").long("log-dir").value_name("DIR").help("where L2 starts new logs"))
                .arg(Arg::new("history-fill").long("history-fill").value_name("zeros|repeat").default_value("zeros")
                    .help("history after a reset: reference zeros, or the first frame repeated (F4)"))
                .arg(Arg::new("clock-order").long("clock-order").value_name("deploy|sim").default_value("deploy")
                    .help("gait clock relative to the frame: reference deploy lag, or training order (F14)"))
                .arg(Arg::new("tilt-limit").long("tilt-limit").value_name("RAD").value_parser(value_parser!(f32)))
                .arg(Arg::new("warm-lead-ms").long("warm-lead-ms").value_name("MS").value_parser(value_parser!(f64)).default_value("2")
                    .help("pull the policy's weights into the cache this long before each tick (0: off)"))
                .arg(Arg::new("threads").long("threads").value_name("1|2").value_parser(value_parser!(u32)).default_value("1")
                    .help("2: split each network's first layer across a second, persistent thread"))
                .arg(Arg::new("lateral-scale").long("lateral-scale").value_name("M/S").value_parser(value_parser!(f32))
                    .help("vy at full stick in lat_vel mode [default 0.36, the reference's, flaw F3]"))
                .arg(Arg::new("sequence").long("sequence").value_name("BUTTON=SEQ").action(ArgAction::Append)
                    .help("bind a behaviour sequence to a d-pad button (up, right, down, left): a built-in (leap, dance, stride) or a scenario-format JSON file; R2 aborts it. Unbound buttons only select trot, as in the reference"))
                .arg(Arg::new("rt-priority").long("rt-priority").value_name("1-99").value_parser(value_parser!(i32))
                    .help("run the loop (and the --threads 2 worker) on SCHED_FIFO at this priority, so other work on the cores cannot delay a tick; needs root, CAP_SYS_NICE or `ulimit -r`. Refused: the runner does not start"))
                .arg(Arg::new("mlock").long("mlock").action(ArgAction::SetTrue).requires("rt-priority")
                    .help("with --rt-priority: also lock memory (mlockall); measured to add 11-102 ms stalls on the dev VM (docs/hal-go1.md), so off by default"))
                .arg(Arg::new("symmetrize").long("symmetrize").action(ArgAction::SetTrue).conflicts_with("as-trained")
                    .help("run the policy mirror-equivariant, ½(π(h) + M·π(M·h)), whatever its file says: takes out a left/right preference (on the virtual Go1 the default's pronk and pace turn ~0.2 rad/s at a zero command; with this ~0.02, and up to 0.08 in a pace entered from the pronk; docs/hal-go1.md), two inferences per tick. Default: as the policy file says (meta.inference), else as trained"))
                .arg(Arg::new("as-trained").long("as-trained").action(ArgAction::SetTrue)
                    .help("run the network's own answer even if the policy file says to symmetrize it (for comparison)"))
                .arg(Arg::new("no-status").long("no-status").action(ArgAction::SetTrue))
                .arg(Arg::new("report-json").long("report-json").value_name("FILE").help("write the timing report here at exit")),
        )
}

fn main() -> ExitCode {
    let m = cli().get_matches();
    let result = match m.subcommand() {
        Some(("echo", a)) => echo(a),
        Some(("send", a)) => send(a),
        Some(("record", a)) => record(a),
        Some(("replay", a)) => replay(a),
        Some(("doctor", a)) => doctor::doctor(a),
        Some(("run", a)) => run(a),
        Some(("sequences", _)) => list_sequences(),
        _ => Err("unknown subcommand".into()),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("wtw-go1: {e}");
            ExitCode::FAILURE
        }
    }
}

type Res = Result<ExitCode, Box<dyn std::error::Error>>;

pub(crate) fn url_of(a: &ArgMatches) -> Result<UdpmUrl, Box<dyn std::error::Error>> {
    Ok(match a.get_one::<String>("url") {
        Some(u) => UdpmUrl::parse(u)?,
        None => UdpmUrl::from_env_or_default()?,
    })
}

fn deadline_of(a: &ArgMatches) -> Option<Instant> {
    a.get_one::<f64>("seconds")
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)))
}

fn channel_list(a: &ArgMatches) -> Option<Vec<String>> {
    a.get_one::<String>("channels").map(|c| {
        c.split(',')
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect()
    })
}

fn echo(a: &ArgMatches) -> Res {
    let channel = a.get_one::<String>("channel").cloned().unwrap_or_default();
    let count = a.get_one::<u64>("count").copied();
    let meta = a.get_flag("meta");
    let deadline = deadline_of(a);
    let mut lcm = Lcm::new(url_of(a)?)?;
    lcm.set_channel_filter(Some(&[channel.as_str()]));
    lcm.subscribe()?;
    let stdout = io::stdout();
    let mut out = stdout.lock();
    let mut n = 0u64;
    while count.is_none_or(|c| n < c) {
        let Some(m) = lcm.recv_until(deadline)? else {
            break;
        };
        let ty =
            BridgeType::for_channel(m.channel).or_else(|| BridgeType::for_fingerprint(m.payload));
        let fields = match ty.map(|t| BridgeMessage::decode(t, m.payload)) {
            Some(Ok(msg)) => bridge_message_to_json(&msg),
            Some(Err(e)) => {
                eprintln!("wtw-go1 echo: {} message {}: {e}", m.channel, m.seqno);
                continue;
            }
            None => serde_json::json!({ "undecoded_bytes": m.payload.len() }),
        };
        let line = if meta {
            serde_json::json!({ "channel": m.channel, "seqno": m.seqno, "type": ty.map(|t| t.type_name()), "fields": fields })
        } else {
            fields
        };
        if writeln!(out, "{line}").is_err() {
            break; // stdout closed (e.g. piped into head)
        }
        let _ = out.flush();
        n += 1;
    }
    Ok(ExitCode::SUCCESS)
}

fn send(a: &ArgMatches) -> Res {
    let channel = a.get_one::<String>("channel").cloned().unwrap_or_default();
    let json: serde_json::Value = serde_json::from_str(
        a.get_one::<String>("json")
            .map(String::as_str)
            .unwrap_or(""),
    )?;
    let ty = BridgeType::for_channel(&channel)
        .ok_or_else(|| format!("unknown channel {channel:?}: the type follows from the bridge channel (leg_control_data, state_estimator_data, rc_command, pd_plustau_targets)"))?;
    let msg = bridge_message_from_json(ty, &json, true)?;
    let mut buf = [0u8; 1024];
    let n = msg.encode(&mut buf)?;
    let mut lcm = Lcm::new(url_of(a)?)?;
    lcm.publish(&channel, &buf[..n])?;
    eprintln!(
        "wtw-go1 send: {} ({} bytes) on {channel}",
        ty.type_name(),
        n
    );
    Ok(ExitCode::SUCCESS)
}

fn record(a: &ArgMatches) -> Res {
    let path = PathBuf::from(a.get_one::<String>("output").cloned().unwrap_or_default());
    let channels = channel_list(a);
    let count = a.get_one::<u64>("count").copied();
    let deadline = deadline_of(a);
    let mut lcm = Lcm::new(url_of(a)?)?;
    if let Some(c) = &channels {
        let refs: Vec<&str> = c.iter().map(String::as_str).collect();
        lcm.set_channel_filter(Some(&refs));
    }
    lcm.subscribe()?;
    let mut w = LogWriter::new(BufWriter::new(std::fs::File::create(&path)?));
    while count.is_none_or(|c| (w.events_written() as u64) < c) {
        let Some(m) = lcm.recv_until(deadline)? else {
            break;
        };
        w.write_event(now_utime(), m.channel, m.payload)?;
        if w.events_written() % 500 == 0 {
            w.flush()?;
        }
    }
    w.flush()?;
    eprintln!(
        "wtw-go1 record: {} events to {}",
        w.events_written(),
        path.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn replay(a: &ArgMatches) -> Res {
    let path = PathBuf::from(a.get_one::<String>("input").cloned().unwrap_or_default());
    let speed = a.get_one::<f64>("speed").copied().unwrap_or(1.0);
    if !(speed > 0.0 && speed.is_finite()) {
        return Err("--speed must be a positive number".into());
    }
    let channels = channel_list(a);
    let reader = LogReader::new(io::BufReader::new(std::fs::File::open(&path)?));
    let mut lcm = Lcm::new(url_of(a)?)?;
    let start = Instant::now();
    let mut first_utime = None;
    let mut n = 0u64;
    for ev in reader {
        let ev = ev?;
        if channels.as_ref().is_some_and(|c| !c.contains(&ev.channel)) {
            continue;
        }
        let t0 = *first_utime.get_or_insert(ev.utime);
        let offset = Duration::from_secs_f64(((ev.utime - t0).max(0) as f64 / 1e6) / speed);
        let when = start + offset;
        let now = Instant::now();
        if when > now {
            std::thread::sleep(when - now);
        }
        lcm.publish(&ev.channel, &ev.data)?;
        n += 1;
    }
    eprintln!("wtw-go1 replay: {n} events from {}", path.display());
    Ok(ExitCode::SUCCESS)
}

/// Behaviour sequences `--sequence` knows by name: the simulator's scenario files of the same
/// name (one file for both; only their command part is used here).
const BUILTIN_SEQUENCES: &[(&str, &str)] = &[
    (
        "leap",
        include_str!("../../sim-harness/scenarios/leap.json"),
    ),
    (
        "dance",
        include_str!("../../sim-harness/scenarios/dance.json"),
    ),
    (
        "stride",
        include_str!("../../sim-harness/scenarios/stride.json"),
    ),
];

fn list_sequences() -> Res {
    for (name, text) in BUILTIN_SEQUENCES {
        let (seq, _) = wtw_hal_go1::runner::BehaviourSequence::from_json(text)
            .map_err(|e| format!("built-in sequence {name}: {e}"))?;
        println!("{name:8} {:5.1} s", seq.seconds());
    }
    Ok(ExitCode::SUCCESS)
}

fn run(a: &ArgMatches) -> Res {
    use wtw_core::controller::{ClockOrder, ControllerOptions, HistoryFill};
    use wtw_core::policy::AnyShape;
    use wtw_core::weights::owned::OwnedTensors;

    // `default`: the project's trained policy embedded in the core (the same bytes `wtw-sim`
    // flies by default).
    let load = |p: &str| {
        if p == "default" {
            OwnedTensors::from_bytes(wtw_core::default_policy::wtwb())
                .map_err(|e| format!("the embedded default policy: {e}"))
        } else {
            OwnedTensors::from_file(Path::new(p)).map_err(|e| format!("loading weights: {e}"))
        }
    };
    let body = load(
        a.get_one::<String>("policy")
            .map(String::as_str)
            .unwrap_or(""),
    )?;
    let adaptation = match a.get_one::<String>("adaptation") {
        Some(p) => load(p)?,
        None => body.clone(),
    };
    // The published shape (30 × 70) or a shape the project's trainer exports (5 or 15 × 70, read
    // from the newest frames of the same 30-frame controller).
    let policy = AnyShape::load_modules(&adaptation.source(), &body.source())
        .map_err(|e| format!("building the policy: {e}"))?;
    let inference = inference_of(a, &body)?;
    let history_fill = match a.get_one::<String>("history-fill").map(String::as_str) {
        Some("repeat") => HistoryFill::RepeatFirstFrame,
        Some("zeros") | None => HistoryFill::Zeros,
        Some(other) => {
            return Err(format!("--history-fill {other:?}: expected zeros or repeat").into())
        }
    };
    let clock_order = match a.get_one::<String>("clock-order").map(String::as_str) {
        Some("sim") => ClockOrder::Sim,
        Some("deploy") | None => ClockOrder::Deploy,
        Some(other) => {
            return Err(format!("--clock-order {other:?}: expected deploy or sim").into())
        }
    };
    let mut options = ControllerOptions {
        history_fill,
        clock_order,
        ..ControllerOptions::default()
    };
    // Numeric options out of range are refused here, naming the option, before any socket.
    let positive = |name: &str, v: Option<f64>, max: f64| match v {
        Some(x) if !(x.is_finite() && x > 0.0 && x <= max) => {
            Err(format!("--{name} {x}: must be a number in (0, {max}]"))
        }
        _ => Ok(()),
    };
    positive("seconds", a.get_one::<f64>("seconds").copied(), 1e7)?;
    positive(
        "tilt-limit",
        a.get_one::<f32>("tilt-limit").map(|&x| f64::from(x)),
        1.6,
    )?;
    if let Some(&x) = a.get_one::<f32>("lateral-scale") {
        if !(x.is_finite() && (0.0..=0.6).contains(&x)) {
            return Err(format!(
                "--lateral-scale {x}: must be in [0, 0.6] m/s (the trained range)"
            )
            .into());
        }
    }
    if let Some(&x) = a.get_one::<f64>("warm-lead-ms") {
        if !(x.is_finite() && (0.0..=19.0).contains(&x)) {
            return Err(format!("--warm-lead-ms {x}: must be in [0, 19]").into());
        }
    }
    if let Some(t) = a.get_one::<f32>("tilt-limit") {
        options.tilt_limit = *t;
    }
    // Before the --threads 2 worker starts, so it inherits the policy (and after the policy is
    // loaded, so its pages are among those locked).
    if let Some(&p) = a.get_one::<i32>("rt-priority") {
        let lock = a.get_flag("mlock");
        let g = wtw_rt::make_realtime(p, lock).map_err(|e| format!("--rt-priority {p}: {e}"))?;
        eprintln!(
            "[wtw-go1] real-time: SCHED_FIFO priority {}, memory {}",
            g.priority,
            if g.memory_locked {
                "locked"
            } else {
                "not locked"
            }
        );
    }
    let policy = match policy {
        AnyShape::Wtw(p) => p,
        trained => {
            if a.get_one::<u32>("threads").copied().unwrap_or(1) != 1 {
                return Err("--threads 2 splits the WTW-shape networks only".into());
            }
            return run_with_inference(a, trained, inference, options);
        }
    };
    match a.get_one::<u32>("threads").copied().unwrap_or(1) {
        1 => run_with_inference(a, policy, inference, options),
        2 => {
            let worker = wtw_core::mlp::threads::Worker::new()?;
            run_with_inference(a, policy.split_first_layers(&worker), inference, options)
        }
        n => Err(format!("--threads {n}: expected 1 or 2").into()),
    }
}

/// The policy run as its file says (`meta.inference`: as trained, or wrapped in the core's
/// mirror-equivariant average `wtw_core::symmetry::Symmetrized`, the one `wtw-sim` flies), unless
/// `--symmetrize` or `--as-trained` says otherwise.
fn run_with_inference<P: wtw_core::policy::Policy>(
    a: &ArgMatches,
    policy: P,
    inference: wtw_core::symmetry::Inference,
    options: wtw_core::controller::ControllerOptions,
) -> Res {
    use wtw_core::observation::FRAME_LEN;
    use wtw_core::symmetry::{Inference, MaybeSymmetrized};
    if inference == Inference::Symmetrized {
        eprintln!(
            "[wtw-go1] policy symmetrized ({}): ½(π(h) + M·π(M·h)), two inferences per tick",
            if a.get_flag("symmetrize") {
                "--symmetrize"
            } else {
                "its file says so"
            }
        );
    }
    let policy = MaybeSymmetrized::<_, { HISTORY_FRAMES * FRAME_LEN }>::new(
        policy,
        inference,
        &wtw_core::GO1_WTW,
    );
    run_controller(a, policy, options)
}

/// How to run the policy: `--symmetrize` or `--as-trained` if given, else what the policy file
/// says (`meta.inference`; a file without it runs as trained). The file is read either way, so
/// a malformed mark is refused whatever the flags say.
fn inference_of(
    a: &ArgMatches,
    body: &wtw_core::weights::owned::OwnedTensors,
) -> Result<wtw_core::symmetry::Inference, String> {
    use wtw_core::symmetry::Inference;
    if let Some(name) = wtw_core::weights::unknown_meta(&body.source()) {
        eprintln!("[wtw-go1] warning: the policy file has an unknown meta tensor {name} (ignored)");
    }
    let forced = Inference::forced(a.get_flag("symmetrize"), a.get_flag("as-trained"));
    // The file first: a flag overrides a well-formed mark, never a malformed one.
    let file =
        Inference::from_source(&body.source()).map_err(|e| format!("the policy file: {e}"))?;
    if forced == Some(Inference::AsTrained) && file == Inference::Symmetrized {
        eprintln!("[wtw-go1] --as-trained: the policy file's mark (symmetrized) is overridden");
    }
    Ok(forced.unwrap_or(file))
}

/// The controller's history length in frames (the reference's 30).
const HISTORY_FRAMES: usize = 30;

/// The runner for any policy (one or two threads): controller, RC, LCM loop, report.
fn run_controller<P: wtw_core::policy::Policy>(
    a: &ArgMatches,
    policy: wtw_core::symmetry::MaybeSymmetrized<
        'static,
        P,
        { HISTORY_FRAMES * wtw_core::observation::FRAME_LEN },
    >,
    options: wtw_core::controller::ControllerOptions,
) -> Res {
    use std::sync::atomic::AtomicBool;
    use std::sync::Arc;
    use wtw_core::controller::Controller;
    use wtw_hal_go1::rc::RcConfig;
    use wtw_hal_go1::run_loop::{run_loop, LcmSensorReader, LcmTargetWriter, LoopConfig};
    use wtw_hal_go1::runner::{Runner, RunnerConfig};

    let robot = wtw_core::GO1_WTW;
    let symmetrized = policy.inference() == wtw_core::symmetry::Inference::Symmetrized;
    let controller = Controller::<_, HISTORY_FRAMES>::new(policy, robot, options)
        .map_err(|e| format!("controller: {e:?}"))?;
    let mut rc = RcConfig::default();
    if let Some(s) = a.get_one::<f32>("lateral-scale") {
        rc.lateral_scale = *s;
    }
    let mut runner = Runner::new(RunnerConfig::from_robot(&robot), rc, controller);
    for spec in a.get_many::<String>("sequence").into_iter().flatten() {
        let (button, name) = spec.split_once('=').ok_or_else(|| {
            format!("--sequence {spec:?}: expected BUTTON=SEQUENCE, e.g. up=leap")
        })?;
        let slot = wtw_hal_go1::runner::DPAD
            .iter()
            .position(|b| *b == button)
            .ok_or_else(|| {
                format!("--sequence {spec:?}: the button is one of up, right, down, left")
            })?;
        let text = match BUILTIN_SEQUENCES.iter().find(|(n, _)| *n == name) {
            Some((_, t)) => (*t).to_string(),
            None => std::fs::read_to_string(name).map_err(|e| {
                format!("--sequence {spec:?}: {name}: {e} (built-ins: leap, dance, stride)")
            })?,
        };
        let (seq, label) = wtw_hal_go1::runner::BehaviourSequence::from_json(&text)
            .map_err(|e| format!("--sequence {spec:?}: {e}"))?;
        eprintln!(
            "[wtw-go1] d-pad {button}: sequence {label:?} ({:.1} s; R2 aborts)",
            seq.seconds()
        );
        runner.bind_sequence(slot, Some(seq));
    }
    // Ctrl-C / SIGTERM end the loop cleanly: damping is published, logs are flushed.
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))?;
    }
    let url = url_of(a)?;
    let mut reader = LcmSensorReader::new(url)?;
    let mut writer = LcmTargetWriter::new(url)?;
    let cfg = LoopConfig {
        max_ticks: a.get_one::<u64>("max-ticks").copied(),
        run_for: a
            .get_one::<f64>("seconds")
            .map(|&s| Duration::from_secs_f64(s)), // validated > 0 above
        status: !a.get_flag("no-status"),
        session_log: a.get_one::<String>("log").map(PathBuf::from),
        l2_log_dir: a.get_one::<String>("log-dir").map(PathBuf::from),
        stop: Some(stop),
        warm_lead: Duration::from_secs_f64(
            a.get_one::<f64>("warm-lead-ms")
                .copied()
                .unwrap_or(2.0) // validated in [0, 19] above
                / 1e3,
        ),
        ..LoopConfig::default()
    };
    eprintln!("[wtw-go1] run on {url}: waiting for bridge state (leg_control_data, state_estimator_data, rc_command)");
    let report = run_loop(&mut reader, &mut writer, &mut runner, &cfg)?;
    let mut summary = report.summary_json();
    let stats = runner.stats();
    summary["out_of_order_dropped"] = reader.out_of_order().into();
    summary["undecodable"] = reader.undecodable.into();
    summary["damping_entries"] = stats.damping_entries.into();
    summary["estops"] = stats.estops.into();
    summary["rc_losses"] = stats.rc_losses.into();
    summary["final_phase"] = runner.phase().name().into();
    summary["sched_fifo_priority"] = wtw_rt::current_fifo_priority().into();
    summary["symmetrized"] = symmetrized.into();
    summary["sequences_started"] = stats.sequences_started.into();
    summary["sequences_finished"] = stats.sequences_finished.into();
    summary["sequences_aborted"] = stats.sequences_aborted.into();
    eprintln!("[wtw-go1] {summary}");
    if let Some(p) = a.get_one::<String>("report-json") {
        std::fs::write(p, format!("{summary}\n"))?;
    }
    Ok(ExitCode::SUCCESS)
}
