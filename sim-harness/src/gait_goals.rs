//! The multi-gait goals `wtw-sim eval` reports against (issue 12 § 2): the paper's per-gait
//! figures (flat-ground tracking, 16 cm platforms, power) and the behaviour-command bands, each
//! with the measured value and a verdict. The measurements come from `eval`'s runs; this module
//! only holds the targets and judges, so the judging is testable without a simulator.

use std::fmt::Write as _;

/// The paper's gaits in its table order.
pub const PAPER_GAITS: [&str; 4] = ["trot", "pronk", "pace", "bound"];

/// The paper's flat-ground figures per gait (r_vx, r_wz, r_cf, r_cv, survival), vx 0.5 m/s.
pub fn paper_flat(gait: &str) -> Option<[f64; 5]> {
    Some(match gait {
        "trot" => [0.95, 0.89, 0.97, 0.98, 1.00],
        "pronk" => [0.94, 0.85, 0.96, 0.98, 1.00],
        "pace" => [0.91, 0.81, 0.96, 0.98, 1.00],
        "bound" => [0.88, 0.86, 0.96, 0.98, 1.00],
        _ => return None,
    })
}

/// The paper's survival on 16 cm platforms (zero-shot) per gait.
pub fn paper_platforms(gait: &str) -> Option<f64> {
    Some(match gait {
        "trot" => 0.88,
        "pronk" => 0.82,
        "pace" => 0.87,
        "bound" => 0.82,
        _ => return None,
    })
}

/// The paper's mechanical power [W] per gait at 0, 1 and 2 m/s.
pub fn paper_power(gait: &str, vx: f32) -> Option<f64> {
    let row = match gait {
        "trot" => [9.0, 24.0, 53.0],
        "pronk" => [32.0, 43.0, 68.0],
        "pace" => [13.0, 25.0, 55.0],
        "bound" => [22.0, 39.0, 78.0],
        _ => return None,
    };
    [0.0f32, 1.0, 2.0]
        .iter()
        .position(|&v| v == vx)
        .map(|i| row[i])
}

/// Every figure must reach this fraction of the paper's.
pub const PAPER_FRACTION: f64 = 0.9;
/// Swing apex against footswing command: least-squares slope at least this, over 0.04–0.20 m.
pub const FOOTSWING_SLOPE_MIN: f64 = 0.7;
/// Mean base height within this of 0.30 m + command [m], over commands −0.15…0.10.
pub const HEIGHT_TOLERANCE_M: f64 = 0.02;
/// The nominal body height the height command offsets [m].
pub const NOMINAL_HEIGHT_M: f64 = 0.30;
/// Measured step frequency within this fraction of the command over 2–4 Hz.
pub const FREQUENCY_TOLERANCE: f64 = 0.05;
/// At zero command, |mean yaw rate| [rad/s] and |mean vy| [m/s] at most this.
pub const DRIFT_MAX: f64 = 0.05;
/// The platforms goal counts survival only from a robot that walked the course: a mean forward
/// speed of at least half the 0.5 m/s command (2.5 m in 10 s; the course starts 0.6 m ahead).
/// A policy that stands or walks backwards never meets a platform, and once scored 1.00.
pub const PLATFORMS_MIN_VX: f64 = 0.25;

/// What `eval` measured for the goals (means over seeds).
#[derive(Clone, Debug, Default)]
pub struct GoalMeasurements {
    /// Per gait: (gait, [r_vx, r_wz, r_cf, r_cv, survival]) on flat ground at vx 0.5.
    pub flat: Vec<(String, [f64; 5])>,
    /// Per gait at zero command: (gait, yaw rate, vx, vy, survival); each is the largest
    /// |mean| over the seeds, so drifts of opposite sign do not cancel. vx is not in issue 12's
    /// wording, but a robot that walks off at a zero command drifts: one export backed away at
    /// 0.49 m/s with yaw and vy inside the band.
    pub drift: Vec<(String, f64, f64, f64, f64)>,
    /// (height command, mean base height, survival).
    pub heights: Vec<(f32, f64, f64)>,
    /// (frequency command, measured steps per second per foot, survival).
    pub frequencies: Vec<(f32, f64, f64)>,
    /// (footswing command, mean swing apex, survival).
    pub footswing: Vec<(f32, f64, f64)>,
    /// Per gait: (gait, survival, mean forward speed) on the 16 cm platforms at vx 0.5.
    pub platforms: Vec<(String, f64, f64)>,
    /// (gait, vx command, mean power, survival).
    pub power: Vec<(String, f32, f64, f64)>,
}

/// An f32 command as the f64 its decimal reads (0.04, not 0.03999999910593033).
fn decimal(x: f32) -> f64 {
    format!("{x}").parse().unwrap_or(x as f64)
}

/// Least-squares slope of y over x (None with fewer than two distinct x).
pub fn slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    Some(points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx)
}

/// A goal's verdict. A goal whose runs fell (survival < 1) is not met, whatever its means say:
/// they cover only the time before the fall.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Met,
    NotMet,
    NotMeasured,
}

impl Verdict {
    fn of(met: bool) -> Self {
        if met {
            Verdict::Met
        } else {
            Verdict::NotMet
        }
    }
    fn text(self) -> &'static str {
        match self {
            Verdict::Met => "**met**",
            Verdict::NotMet => "not met",
            Verdict::NotMeasured => "not measured",
        }
    }
}

/// One row of the goals table: (goal, measured, verdict).
pub type GoalRow = (String, String, Verdict);

fn fell_note(survival: f64) -> String {
    if survival < 1.0 {
        format!("; **fell** (survival {survival:.2})")
    } else {
        String::new()
    }
}

/// Judges every goal; one with no measurement is listed as not measured.
pub fn judge(m: &GoalMeasurements) -> Vec<GoalRow> {
    let mut rows = Vec::new();
    let not_measured = |rows: &mut Vec<GoalRow>, goal: String| {
        rows.push((goal, "–".into(), Verdict::NotMeasured));
    };
    for gait in PAPER_GAITS {
        let goal =
            format!("{gait}, flat, vx 0.5: r_vx / r_wz / r_cf / r_cv / survival ≥ 0.9 × paper");
        let (Some((_, ours)), Some(paper)) =
            (m.flat.iter().find(|(g, _)| g == gait), paper_flat(gait))
        else {
            not_measured(&mut rows, goal);
            continue;
        };
        let ratios: Vec<f64> = ours.iter().zip(paper).map(|(o, p)| o / p).collect();
        let worst = ratios.iter().cloned().fold(f64::INFINITY, f64::min);
        rows.push((
            goal,
            format!(
                "{} (× paper {})",
                ours.map(|v| format!("{v:.3}")).join(" / "),
                ratios
                    .iter()
                    .map(|r| format!("{r:.2}"))
                    .collect::<Vec<_>>()
                    .join(" / ")
            ),
            Verdict::of(worst >= PAPER_FRACTION),
        ));
    }
    let in_range = |lo: f64, hi: f64, x: f64| x >= lo - 1e-6 && x <= hi + 1e-6;
    let survival = |v: &[(f64, f64, f64)]| v.iter().map(|p| p.2).fold(1.0, f64::min);
    let pick = |v: &[(f32, f64, f64)], lo: f64, hi: f64| -> Vec<(f64, f64, f64)> {
        v.iter()
            .map(|&(x, y, s)| (decimal(x), y, s))
            .filter(|p| in_range(lo, hi, p.0))
            .collect()
    };
    let goal = format!("swing apex follows footswing 0.04–0.20 m: slope ≥ {FOOTSWING_SLOPE_MIN}");
    let swing = pick(&m.footswing, 0.04, 0.20);
    let xy: Vec<(f64, f64)> = swing.iter().map(|p| (p.0, p.1)).collect();
    match slope(&xy) {
        Some(k) => rows.push((
            goal,
            format!(
                "slope {k:.2} (apex {}){}",
                join_pairs(&xy, 3),
                fell_note(survival(&swing))
            ),
            Verdict::of(k >= FOOTSWING_SLOPE_MIN && survival(&swing) >= 1.0),
        )),
        None => not_measured(&mut rows, goal),
    }
    sweep_goal(
        &mut rows,
        "body height within ±2 cm of 0.30 + command over −0.15…0.10 m",
        &pick(&m.heights, -0.15, 0.10),
        (
            |h, z| (z - (NOMINAL_HEIGHT_M + h)).abs(),
            HEIGHT_TOLERANCE_M,
        ),
        (
            |worst, pairs| format!("worst {:.1} cm off (height {pairs})", worst * 100.0),
            3,
        ),
    );
    sweep_goal(
        &mut rows,
        "step frequency within ±5 % of the command over 2–4 Hz",
        &pick(&m.frequencies, 2.0, 4.0),
        (|f, s| (s - f).abs() / f, FREQUENCY_TOLERANCE),
        (
            |worst, pairs| format!("worst {:.1} % ({pairs})", worst * 100.0),
            2,
        ),
    );
    for gait in PAPER_GAITS {
        let goal =
            format!("{gait}, zero command: |yaw rate| ≤ 0.05 rad/s, |vx| and |vy| ≤ 0.05 m/s");
        match m.drift.iter().find(|d| d.0 == gait) {
            Some((_, yaw, vx, vy, surv)) => rows.push((
                goal,
                format!(
                    "yaw rate {yaw:.3}, vx {vx:.3}, vy {vy:.3} (largest |mean| over seeds){}",
                    fell_note(*surv)
                ),
                Verdict::of(
                    yaw.abs() <= DRIFT_MAX
                        && vx.abs() <= DRIFT_MAX
                        && vy.abs() <= DRIFT_MAX
                        && *surv >= 1.0,
                ),
            )),
            None => not_measured(&mut rows, goal),
        }
    }
    for gait in PAPER_GAITS {
        let paper = paper_platforms(gait).unwrap_or(1.0);
        let goal = format!(
            "{gait}, 16 cm platforms: survival ≥ 0.9 × paper ({paper:.2}), walking ≥ {PLATFORMS_MIN_VX} m/s"
        );
        match m.platforms.iter().find(|p| p.0 == gait) {
            Some((_, survival, vx)) => rows.push((
                goal,
                format!(
                    "{survival:.2} (× paper {:.2}), walking {vx:.2} m/s{}",
                    survival / paper,
                    if *vx < PLATFORMS_MIN_VX {
                        format!(": short of the course (needs ≥ {PLATFORMS_MIN_VX} m/s)")
                    } else {
                        String::new()
                    }
                ),
                Verdict::of(survival / paper >= PAPER_FRACTION && *vx >= PLATFORMS_MIN_VX),
            )),
            None => not_measured(&mut rows, goal),
        }
    }
    rows
}

/// A goal over a command sweep, (command, measured, survival) per point: met when the worst
/// `error(command, measured)` is within `tolerance` and the robot never fell.
fn sweep_goal(
    rows: &mut Vec<GoalRow>,
    goal: &str,
    points: &[(f64, f64, f64)],
    (error, tolerance): (impl Fn(f64, f64) -> f64, f64),
    (describe, digits): (impl Fn(f64, String) -> String, usize),
) {
    if points.is_empty() {
        rows.push((goal.to_string(), "–".into(), Verdict::NotMeasured));
        return;
    }
    let worst = points.iter().map(|p| error(p.0, p.1)).fold(0.0, f64::max);
    let survival = points.iter().map(|p| p.2).fold(1.0, f64::min);
    let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1)).collect();
    rows.push((
        goal.to_string(),
        format!(
            "{}{}",
            describe(worst, join_pairs(&xy, digits)),
            fell_note(survival)
        ),
        Verdict::of(worst <= tolerance && survival >= 1.0),
    ));
}

fn join_pairs(points: &[(f64, f64)], digits: usize) -> String {
    points
        .iter()
        .map(|(x, y)| format!("{x}→{y:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The goals as Markdown: the verdict table, then power beside the paper's (no verdict: the
/// paper's power is a different robot's hardware, so it is a comparison, not a goal).
pub fn render(m: &GoalMeasurements, condition: &str) -> String {
    let mut md = String::new();
    let rows = judge(m);
    let met = rows.iter().filter(|r| r.2 == Verdict::Met).count();
    let _ = writeln!(
        md,
        "## Issue 12's goals ({condition}): {met} of {} met\n",
        rows.len()
    );
    let _ = writeln!(md, "| goal | measured | verdict |");
    let _ = writeln!(md, "|---|---|---|");
    for (goal, measured, ok) in &rows {
        let _ = writeln!(md, "| {goal} | {measured} | {} |", ok.text());
    }
    let with_paper: Vec<_> = m
        .power
        .iter()
        .filter_map(|(g, vx, w, s)| paper_power(g, *vx).map(|p| (g, vx, w, s, p)))
        .collect();
    if !with_paper.is_empty() {
        let _ = writeln!(md, "\n| gait | vx cmd | power [W] | paper [W] | survival |");
        let _ = writeln!(md, "|---|---:|---:|---:|---:|");
        for (g, vx, w, s, p) in with_paper {
            let _ = writeln!(md, "| {g} | {vx} | {w:.1} | {p:.0} | {s:.2} |");
        }
    }
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_line_and_of_too_few_points() {
        let pts: Vec<(f64, f64)> = [0.04, 0.08, 0.12, 0.2]
            .iter()
            .map(|&h| (h, 0.8 * h + 0.01))
            .collect();
        assert!((slope(&pts).unwrap() - 0.8).abs() < 1e-12);
        assert_eq!(slope(&pts[..1]), None);
        assert_eq!(slope(&[(0.1, 1.0), (0.1, 2.0)]), None);
    }

    #[test]
    fn verdicts_follow_the_goals() {
        let mut m = GoalMeasurements {
            flat: vec![
                ("trot".into(), [0.95, 0.89, 0.97, 0.98, 1.0]),
                // r_cf 0.85 of 0.96 is 0.885 × paper: below 0.9.
                ("pronk".into(), [0.94, 0.85, 0.85, 0.98, 1.0]),
            ],
            footswing: [0.04f32, 0.08, 0.12, 0.16, 0.2]
                .iter()
                .map(|&h| (h, 0.05, 1.0))
                .collect(),
            heights: vec![(-0.15, 0.16, 1.0), (0.0, 0.29, 1.0), (0.1, 0.39, 1.0)],
            frequencies: vec![(2.0, 1.88, 1.0), (3.0, 3.0, 1.0), (4.0, 4.1, 1.0)],
            drift: vec![
                ("trot".into(), 0.07, 0.0, 0.0, 1.0),
                ("pace".into(), -0.01, 0.03, 0.04, 1.0),
                ("bound".into(), 0.0, 0.0, 0.0, 0.5),
                // Yaw and vy inside the band, walking off backwards.
                ("pronk".into(), 0.01, -0.49, 0.01, 1.0),
            ],
            platforms: vec![
                ("trot".into(), 0.80, 0.45),
                ("bound".into(), 0.70, 0.45),
                // Survives because it never reaches the course.
                ("pace".into(), 1.00, -0.17),
            ],
            power: vec![
                ("trot".into(), 1.0, 30.0, 1.0),
                ("trot".into(), 0.5, 20.0, 1.0),
            ],
        };
        let rows = judge(&m);
        let get = |rows: &[GoalRow], needle: &str| {
            rows.iter().find(|r| r.0.starts_with(needle)).unwrap().2
        };
        use Verdict::*;
        assert_eq!(get(&rows, "trot, flat"), Met);
        assert_eq!(get(&rows, "pronk, flat"), NotMet);
        assert_eq!(get(&rows, "pace, flat"), NotMeasured);
        assert_eq!(get(&rows, "swing apex"), NotMet); // flat apex: slope 0
        assert_eq!(get(&rows, "body height"), Met); // worst 1 cm
        assert_eq!(get(&rows, "step frequency"), NotMet); // 2 Hz → 1.88 is 6 %
        assert_eq!(get(&rows, "trot, zero command"), NotMet);
        assert_eq!(get(&rows, "pace, zero command"), Met);
        assert_eq!(get(&rows, "bound, zero command"), NotMet); // no drift, but it fell
        assert_eq!(get(&rows, "pronk, zero command"), NotMet);
        assert_eq!(get(&rows, "trot, 16 cm"), Met); // 0.80 / 0.88 = 0.91
        assert_eq!(get(&rows, "bound, 16 cm"), NotMet); // 0.70 / 0.82 = 0.85
        assert_eq!(get(&rows, "pace, 16 cm"), NotMet); // survival 1.00, walking backwards
        assert_eq!(get(&rows, "pronk, 16 cm"), NotMeasured);
        assert_eq!(rows.len(), 4 + 3 + 4 + 4);
        m.heights.push((0.05, 0.38, 1.0)); // 3 cm off
        assert_eq!(get(&judge(&m), "body height"), NotMet);
        m.heights.truncate(3);
        m.heights[1].2 = 0.9; // a fall in the sweep
        assert_eq!(get(&judge(&m), "body height"), NotMet);
        let md = render(&m, "test");
        assert!(md.contains("| trot | 1 | 30.0 | 24 | 1.00 |"), "{md}");
        assert!(
            !md.contains("| trot | 0.5 |"),
            "no paper figure at 0.5 m/s: {md}"
        );
        assert!(
            md.contains("0.04→0.050"),
            "commands print as decimals: {md}"
        );
        assert!(md.contains(": 3 of 15 met"), "{md}");
    }
}
