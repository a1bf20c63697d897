//! The runner's I/O loop: a small trait pair (read bridge messages / write targets), their LCM
//! implementations, and the 50 Hz loop that is triggered by fresh state with a deadline.
//!
//! Timing: the tick grid is phase-locked to the bridge's 500 Hz clock. A tick runs as soon as the
//! first leg message received at or after `due` arrives — the state is then microseconds old —
//! or at `due + grace` if none comes (the watchdog then counts the silence). After a triggered
//! tick the next `due` is `trigger + period − lead`, half a bridge period before the leg message
//! expected 10 bridge ticks later, so the loop neither drifts from the bridge nor jitters by a
//! whole bridge period when the two clocks' phases beat; without a trigger `due += period`.
//! Between ticks every message is fed to the state machine, so RC presses shorter than a period
//! are not missed. Nothing sleeps: waiting is a socket receive with a timeout.

use crate::lcm::eventlog::{now_utime, LogWriter};
use crate::lcm::messages::channel;
use crate::lcm::order::NewestOnly;
use crate::lcm::transport::Lcm;
use crate::lcm::url::UdpmUrl;
use crate::lcm::{LegControlData, PdTauTargets, RcCommand, StateEstimator};
use crate::runner::{ControlLaw, Phase, Runner, TickEvents};
use std::fs::File;
use std::io::{self, BufWriter, IsTerminal, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// One decoded bridge message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BridgeInput {
    Leg(LegControlData),
    Imu(StateEstimator),
    Rc(RcCommand),
}

/// Where bridge messages come from.
pub trait ReadSensors {
    /// The next bridge message and when it was received, or `None` once `deadline` passes.
    fn read(&mut self, deadline: Instant) -> io::Result<Option<(BridgeInput, Instant)>>;
}

/// Where targets go.
pub trait WriteTargets {
    fn write(&mut self, targets: &PdTauTargets) -> io::Result<()>;
}

/// Reads the bridge's three state channels over LCM; undecodable messages are counted, skipped,
/// and so are duplicated or late (reordered) datagrams: per channel, only a message newer than
/// the last one used (by the bridge's LCM sequence number) is passed on, so the state the
/// controller sees never goes back in time.
pub struct LcmSensorReader {
    lcm: Lcm,
    pub undecodable: u64,
    order: [NewestOnly<std::net::SocketAddr>; 3],
    origin: Instant,
    /// Raw copies for the optional per-tick log: (channel, payload) of the last message read.
    last_raw: Option<(&'static str, [u8; 272], usize)>,
}

impl LcmSensorReader {
    pub fn new(url: UdpmUrl) -> io::Result<Self> {
        let mut lcm = Lcm::new(url)?;
        lcm.set_channel_filter(Some(&[
            channel::LEG_CONTROL_DATA,
            channel::STATE_ESTIMATOR_DATA,
            channel::RC_COMMAND,
        ]));
        lcm.subscribe()?;
        Ok(LcmSensorReader {
            lcm,
            undecodable: 0,
            order: [NewestOnly::new(); 3],
            origin: Instant::now(),
            last_raw: None,
        })
    }

    pub fn transport(&self) -> &Lcm {
        &self.lcm
    }

    /// Duplicated or out-of-order datagrams dropped so far (all three channels).
    pub fn out_of_order(&self) -> u64 {
        self.order.iter().map(|o| o.dropped()).sum()
    }

    /// The raw bytes of the last message `read` returned (for logging).
    pub fn last_raw(&self) -> Option<(&'static str, &[u8])> {
        self.last_raw.as_ref().map(|(c, b, n)| (*c, &b[..*n]))
    }
}

impl ReadSensors for LcmSensorReader {
    fn read(&mut self, deadline: Instant) -> io::Result<Option<(BridgeInput, Instant)>> {
        loop {
            let Some(m) = self.lcm.recv_until(Some(deadline))? else {
                return Ok(None);
            };
            let slot = match m.channel {
                channel::STATE_ESTIMATOR_DATA => 0,
                channel::LEG_CONTROL_DATA => 1,
                channel::RC_COMMAND => 2,
                _ => continue,
            };
            let at_us = m
                .received_at
                .saturating_duration_since(self.origin)
                .as_micros() as i64;
            if !self.order[slot].accept(m.source, m.seqno, at_us) {
                continue;
            }
            let (name, input) = match m.channel {
                channel::LEG_CONTROL_DATA => (
                    channel::LEG_CONTROL_DATA,
                    LegControlData::decode(m.payload).map(BridgeInput::Leg),
                ),
                channel::STATE_ESTIMATOR_DATA => (
                    channel::STATE_ESTIMATOR_DATA,
                    StateEstimator::decode(m.payload).map(BridgeInput::Imu),
                ),
                channel::RC_COMMAND => (
                    channel::RC_COMMAND,
                    RcCommand::decode(m.payload).map(BridgeInput::Rc),
                ),
                _ => continue,
            };
            match input {
                Ok(i) => {
                    let mut raw = [0u8; 272];
                    let n = m.payload.len().min(raw.len());
                    raw[..n].copy_from_slice(&m.payload[..n]);
                    self.last_raw = Some((name, raw, n));
                    return Ok(Some((i, m.received_at)));
                }
                Err(_) => self.undecodable += 1,
            }
        }
    }
}

/// Publishes targets on `pd_plustau_targets`.
pub struct LcmTargetWriter {
    lcm: Lcm,
}

impl LcmTargetWriter {
    pub fn new(url: UdpmUrl) -> io::Result<Self> {
        Ok(LcmTargetWriter {
            lcm: Lcm::new(url)?,
        })
    }
}

impl WriteTargets for LcmTargetWriter {
    fn write(&mut self, targets: &PdTauTargets) -> io::Result<()> {
        self.lcm
            .publish_message(channel::PD_PLUSTAU_TARGETS, targets)
    }
}

/// A fixed-size latency histogram in µs (bounded memory however long the run).
#[derive(Clone)]
pub struct Histogram {
    bins: Vec<u32>,
    overflow: u64,
    count: u64,
    max_us: u64,
    sum_us: f64,
    sum_sq_us: f64,
}

impl Histogram {
    /// 1 µs bins up to `range_us`.
    pub fn new(range_us: usize) -> Self {
        Histogram {
            bins: vec![0; range_us],
            overflow: 0,
            count: 0,
            max_us: 0,
            sum_us: 0.0,
            sum_sq_us: 0.0,
        }
    }
    pub fn record(&mut self, d: Duration) {
        let us = d.as_micros() as u64;
        match self.bins.get_mut(us as usize) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_us = self.max_us.max(us);
        self.sum_us += us as f64;
        self.sum_sq_us += (us as f64) * (us as f64);
    }
    pub fn count(&self) -> u64 {
        self.count
    }
    pub fn max_us(&self) -> u64 {
        self.max_us
    }
    pub fn mean_us(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_us / self.count as f64
        }
    }
    pub fn std_us(&self) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let m = self.mean_us();
        (self.sum_sq_us / self.count as f64 - m * m).max(0.0).sqrt()
    }
    /// The p-th percentile (0..100), to bin resolution; overflowed samples count as the max.
    pub fn percentile_us(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p / 100.0) * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (us, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= rank {
                return us as u64;
            }
        }
        self.max_us
    }
}

/// Settings of the loop.
#[derive(Clone, Debug)]
pub struct LoopConfig {
    pub period: Duration,
    /// How long after `due` a tick waits for fresh leg data before running anyway.
    pub grace: Duration,
    /// How early `due` is set before the leg message expected one period after the last trigger
    /// (half the bridge's 2 ms period).
    pub lead: Duration,
    pub max_ticks: Option<u64>,
    pub run_for: Option<Duration>,
    /// Print the live status line (to stderr).
    pub status: bool,
    /// Log every bridge message and every published target to this LCM log.
    pub session_log: Option<PathBuf>,
    /// L2 logs go to new files in this folder.
    pub l2_log_dir: Option<PathBuf>,
    /// Set (e.g. by SIGINT/SIGTERM) to end the loop at the next tick.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Damping commands published after the loop ends, one period apart, so the bridge (which
    /// holds the last target forever, upstream flaw F6) is not left holding a pose when the
    /// runner exits. 0 leaves the last target in place.
    pub exit_damping_ticks: u32,
    /// kd of those damping commands [N·m·s/rad].
    pub exit_damping_kd: f32,
    /// This long before a tick is due, the control law warms up (pulls the policy's weights into
    /// the cache, ~0.15 ms of streaming); zero disables it.
    pub warm_lead: Duration,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            period: Duration::from_millis(20),
            grace: Duration::from_millis(4),
            lead: Duration::from_millis(1),
            max_ticks: None,
            run_for: None,
            status: true,
            session_log: None,
            l2_log_dir: None,
            stop: None,
            exit_damping_ticks: 25,
            exit_damping_kd: wtw_core::GO1_WTW.safe_kd,
            warm_lead: Duration::from_millis(2),
        }
    }
}

/// Timing figures of a run.
#[derive(Clone)]
pub struct LoopReport {
    /// Receive of the triggering leg datagram → targets handed to the socket.
    pub latency: Histogram,
    /// Age of the leg state when the tick ran.
    pub state_age: Histogram,
    /// Tick-to-tick interval.
    pub period: Histogram,
    pub ticks: u64,
    /// Ticks that ran at the deadline because no fresh leg data came.
    pub untriggered: u64,
    /// Ticks more than one period late (grid resynchronised).
    pub overruns: u64,
    pub published: u64,
    /// Times the control law was warmed before a tick.
    pub warmups: u64,
}

impl LoopReport {
    pub fn summary_json(&self) -> serde_json::Value {
        let h = |h: &Histogram| {
            serde_json::json!({
                "n": h.count(), "p50_us": h.percentile_us(50.0), "p99_us": h.percentile_us(99.0),
                "max_us": h.max_us(), "mean_us": h.mean_us(), "std_us": h.std_us(),
            })
        };
        serde_json::json!({
            "ticks": self.ticks, "untriggered": self.untriggered, "overruns": self.overruns,
            "published": self.published, "warmups": self.warmups, "latency": h(&self.latency), "state_age": h(&self.state_age),
            "period": h(&self.period),
        })
    }
}

struct Logs {
    session: Option<LogWriter<BufWriter<File>>>,
    l2: Option<LogWriter<BufWriter<File>>>,
}

impl Logs {
    fn write(&mut self, channel: &str, data: &[u8]) {
        let t = now_utime();
        for w in [&mut self.session, &mut self.l2].into_iter().flatten() {
            // A log that fails to write must not stop the control loop.
            let _ = w.write_event(t, channel, data);
        }
    }
}

fn open_log(path: &std::path::Path) -> io::Result<LogWriter<BufWriter<File>>> {
    Ok(LogWriter::new(BufWriter::with_capacity(
        1 << 16,
        File::create(path)?,
    )))
}

/// Runs the loop until `max_ticks` / `run_for` (forever if neither).
pub fn run_loop<L: ControlLaw>(
    reader: &mut LcmSensorReader,
    writer: &mut dyn WriteTargets,
    runner: &mut Runner<L>,
    cfg: &LoopConfig,
) -> io::Result<LoopReport> {
    run_loop_with(reader, writer, runner, cfg, |r| {
        r.last_raw().map(|(c, b)| (c.to_string(), b.to_vec()))
    })
}

/// The loop, generic over the reader; `raw_of` gives the raw bytes of the last message for logs.
pub fn run_loop_with<R: ReadSensors, L: ControlLaw>(
    reader: &mut R,
    writer: &mut dyn WriteTargets,
    runner: &mut Runner<L>,
    cfg: &LoopConfig,
    raw_of: impl Fn(&R) -> Option<(String, Vec<u8>)>,
) -> io::Result<LoopReport> {
    let origin = Instant::now();
    let us = |t: Instant| t.saturating_duration_since(origin).as_micros() as i64;
    let mut report = LoopReport {
        latency: Histogram::new(20_000),
        state_age: Histogram::new(100_000),
        period: Histogram::new(100_000),
        ticks: 0,
        untriggered: 0,
        overruns: 0,
        published: 0,
        warmups: 0,
    };
    let mut logs = Logs {
        session: cfg.session_log.as_deref().map(open_log).transpose()?,
        l2: None,
    };
    let end = cfg.run_for.map(|d| origin + d);
    let mut due = Instant::now();
    let mut last_tick: Option<Instant> = None;
    let mut last_leg_at: Option<Instant> = None;
    let mut status = StatusLine::new(cfg.status);
    let mut last_phase = runner.phase().name();
    let mut pd_buf = [0u8; PdTauTargets::ENCODED_SIZE];
    loop {
        if cfg.max_ticks.is_some_and(|n| report.ticks >= n)
            || end.is_some_and(|e| Instant::now() >= e)
            || cfg
                .stop
                .as_ref()
                .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
        {
            break;
        }
        // The watchdog gets its own deadline: the moment the last leg message becomes
        // `watchdog_periods` old (plus 100 µs against µs truncation), so damping is commanded
        // then, not up to a period later at the next grid tick. Once per silence.
        let watchdog_at = last_leg_at
            .map(|t| {
                t + cfg.period * runner.config().watchdog_periods.max(1) as u32
                    + Duration::from_micros(100)
            })
            .filter(|w| last_tick.is_none_or(|lt| *w > lt));
        let deadline = match watchdog_at {
            Some(w) => w.min(due + cfg.grace),
            None => due + cfg.grace,
        };
        let mut trigger = None;
        // Warm the law once per period, `warm_lead` before the tick is due, while waiting.
        let warm_at = due
            .checked_sub(cfg.warm_lead)
            .filter(|_| !cfg.warm_lead.is_zero());
        let mut warmed = warm_at.is_none();
        loop {
            let read_until = match warm_at {
                Some(w) if !warmed => deadline.min(w),
                _ => deadline,
            };
            let Some((input, at)) = reader.read(read_until)? else {
                if !warmed {
                    runner.warm();
                    report.warmups += 1;
                    warmed = true;
                    continue;
                }
                break;
            };
            if !warmed && warm_at.is_some_and(|w| Instant::now() >= w) {
                runner.warm();
                report.warmups += 1;
                warmed = true;
            }
            if logs.session.is_some() || logs.l2.is_some() {
                if let Some((c, b)) = raw_of(reader) {
                    logs.write(&c, &b);
                }
            }
            match input {
                BridgeInput::Leg(m) => {
                    runner.on_leg(&m, us(at));
                    last_leg_at = Some(at);
                    if at >= due {
                        trigger = Some(at);
                        break;
                    }
                }
                BridgeInput::Imu(m) => runner.on_imu(&m, us(at)),
                BridgeInput::Rc(m) => runner.on_rc(&m, us(at)),
            }
        }
        let now = Instant::now();
        let (targets, events) = runner.tick(us(now), now_utime());
        if let Some(t) = &targets {
            writer.write(t)?;
            report.published += 1;
        }
        let done = Instant::now();
        report.ticks += 1;
        match trigger {
            Some(at) => report.latency.record(done - at),
            None => report.untriggered += 1,
        }
        if let Some(at) = last_leg_at {
            report.state_age.record(now.saturating_duration_since(at));
        }
        if let Some(prev) = last_tick {
            report.period.record(now - prev);
        }
        last_tick = Some(now);
        if let Some(t) = &targets {
            if logs.session.is_some() || logs.l2.is_some() {
                if let Ok(n) = t.encode(&mut pd_buf) {
                    logs.write(channel::PD_PLUSTAU_TARGETS, &pd_buf[..n]);
                }
            }
        }
        handle_events(&events, &mut logs, cfg)?;
        let phase = runner.phase().name();
        if phase != last_phase {
            status.announce(&format!(
                "{} -> {}{}",
                last_phase,
                phase,
                prompt(&runner.phase())
            ));
            last_phase = phase;
        }
        if let Some(slot) = events.sequence_started {
            let button = crate::runner::DPAD
                .get(usize::from(slot))
                .copied()
                .unwrap_or("?");
            status.announce(&format!(
                "d-pad {button}: behaviour sequence started (R2 aborts)"
            ));
        }
        if events.sequence_finished {
            status.announce("behaviour sequence finished: back to the sticks");
        }
        if events.sequence_aborted {
            status.announce("behaviour sequence aborted (R2): back to the sticks");
        }
        if events.rc_lost {
            status.announce(
                "rc_command lost: sticks read as centred (walking stops) until it returns",
            );
        }
        if events.rc_restored {
            status.announce("rc_command back: sticks live again");
        }
        if events.rc.left_mode_changed || events.rc.right_mode_changed {
            status.announce(&format!(
                "stick modes: left {} / right {}",
                runner.rc().left_mode().name(),
                runner.rc().right_mode().name()
            ));
        }
        status.update(now, runner, &report);
        due = match trigger {
            Some(at) => at + cfg.period - cfg.lead,
            // An early watchdog tick leaves the grid where it was.
            None if now < due => due,
            None => due + cfg.period,
        };
        if due + cfg.period < done {
            // More than a period behind (a stall): resynchronise instead of bursting.
            report.overruns += 1;
            due = done + cfg.period;
        }
    }
    // Leave the robot in the safe state, not holding the last pose at kp 20.
    let damping = wtw_core::JointTargets::damping(cfg.exit_damping_kd);
    for k in 0..cfg.exit_damping_ticks {
        let pd = crate::runner::to_pd_targets(&damping, now_utime());
        writer.write(&pd)?;
        report.published += 1;
        if logs.session.is_some() {
            if let Ok(n) = pd.encode(&mut pd_buf) {
                logs.write(channel::PD_PLUSTAU_TARGETS, &pd_buf[..n]);
            }
        }
        if k + 1 < cfg.exit_damping_ticks {
            std::thread::sleep(cfg.period);
        }
    }
    for w in [logs.session.as_mut(), logs.l2.as_mut()]
        .into_iter()
        .flatten()
    {
        w.flush()?;
    }
    status.finish();
    Ok(report)
}

fn prompt(p: &Phase) -> &'static str {
    match p {
        Phase::WaitCalibrate { .. } => " (press R2 to calibrate: the robot will stand)",
        Phase::WaitStart { .. } => " (press R2 to start the controller)",
        Phase::Damping(_) => " (damping; press R2 to stand up again)",
        _ => "",
    }
}

fn handle_events(ev: &TickEvents, logs: &mut Logs, cfg: &LoopConfig) -> io::Result<()> {
    if ev.log_start {
        if let Some(dir) = &cfg.l2_log_dir {
            std::fs::create_dir_all(dir)?;
            let path = dir.join(format!("wtw-{}.lcmlog", now_utime()));
            eprintln!("[wtw-go1] L2: logging to {}", path.display());
            logs.l2 = Some(open_log(&path)?);
        } else {
            eprintln!("[wtw-go1] L2: logging requested but no --log-dir given");
        }
    }
    if ev.log_stop {
        if let Some(mut w) = logs.l2.take() {
            w.flush()?;
            eprintln!("[wtw-go1] L2: log closed ({} events)", w.events_written());
        }
    }
    Ok(())
}

/// The live one-line status (rate, state age, phase, gait, modes, faults), redrawn twice a second
/// on a terminal, printed every 5 s otherwise.
struct StatusLine {
    enabled: bool,
    tty: bool,
    last: Option<Instant>,
    ticks_at_last: u64,
}

impl StatusLine {
    fn new(enabled: bool) -> Self {
        StatusLine {
            enabled,
            tty: io::stderr().is_terminal(),
            last: None,
            ticks_at_last: 0,
        }
    }

    fn announce(&mut self, line: &str) {
        if self.enabled {
            let mut e = io::stderr().lock();
            let _ = if self.tty {
                writeln!(e, "\r\x1b[2K[wtw-go1] {line}")
            } else {
                writeln!(e, "[wtw-go1] {line}")
            };
        }
    }

    fn update<L: ControlLaw>(&mut self, now: Instant, runner: &Runner<L>, report: &LoopReport) {
        if !self.enabled {
            return;
        }
        let every = if self.tty {
            Duration::from_millis(500)
        } else {
            Duration::from_secs(5)
        };
        let Some(last) = self.last else {
            self.last = Some(now);
            return;
        };
        if now - last < every {
            return;
        }
        let rate = (report.ticks - self.ticks_at_last) as f64 / (now - last).as_secs_f64();
        self.last = Some(now);
        self.ticks_at_last = report.ticks;
        let s = runner.stats();
        let line = format!(
            "{:<22} {:5.1} Hz | state age {:5.2} ms | in→out p99 {:5.3} ms | gait {} | L {} R {} | log {} | damping {} estop {} bad-stick {}",
            runner.phase().name(),
            rate,
            s.last_state_age_us as f64 / 1000.0,
            report.latency.percentile_us(99.0) as f64 / 1000.0,
            runner.rc().gait().name(),
            runner.rc().left_mode().name(),
            runner.rc().right_mode().name(),
            if runner.logging() { "on" } else { "off" },
            s.damping_entries,
            s.estops,
            s.bad_sticks,
        );
        let mut e = io::stderr().lock();
        let _ = if self.tty {
            write!(e, "\r\x1b[2K{line}")
        } else {
            writeln!(e, "{line}")
        };
        let _ = e.flush();
    }

    fn finish(&mut self) {
        if self.enabled && self.tty {
            eprintln!();
        }
    }
}
