//! PNG plots of a run: commanded vs measured contact per foot (as the paper's Figure 2),
//! velocity tracking, joint torques; and heat maps for `wtw-sim eval`.

use crate::runner::TraceTick;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

use crate::sim::FEET;
const JOINTS: [&str; 12] = [
    "FR hip", "FR thigh", "FR calf", "FL hip", "FL thigh", "FL calf", "RR hip", "RR thigh",
    "RR calf", "RL hip", "RL thigh", "RL calf",
];
/// Font files tried in order (plotters draws text with a TrueType font it is given).
const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation/LiberationSans-Regular.ttf",
];

pub(crate) fn ensure_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let from_env = std::env::var("WTW_SIM_FONT").ok();
        let paths = from_env
            .iter()
            .map(String::as_str)
            .chain(FONT_CANDIDATES.iter().copied());
        for path in paths {
            if let Ok(bytes) = std::fs::read(path) {
                // One font for the life of the process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(
            "no TrueType font found for plot labels: install fonts-dejavu-core or set WTW_SIM_FONT"
                .into(),
        )
    })
    .clone()
}

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plot: {e}")
}

/// Writes contacts.png, velocity.png and torques.png into `dir`; returns their paths.
pub fn write_run_plots(
    dir: &Path,
    title: &str,
    trace: &[TraceTick],
) -> Result<Vec<String>, String> {
    ensure_font()?;
    if trace.is_empty() {
        return Err("plot: empty trace".into());
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let t_end = trace.last().map(|t| t.t).unwrap_or(1.0).max(0.1);
    let mut written = Vec::new();

    // Figure 2 style: per foot, the commanded contact probability (grey band) and the measured
    // contact (solid bar).
    let path = dir.join("contacts.png");
    {
        let root = BitMapBackend::new(&path, (1200, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(
                &format!("{title}: contact schedule (grey = commanded, black = measured)"),
                ("sans-serif", 20),
            )
            .map_err(err)?;
        let rows = root.split_evenly((4, 1));
        for (k, area) in rows.iter().enumerate() {
            let mut chart = ChartBuilder::on(area)
                .margin(4)
                .x_label_area_size(if k == 3 { 30 } else { 0 })
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..t_end, 0.0..1.0)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .y_labels(0)
                .y_desc(FEET[k])
                .x_desc(if k == 3 { "t [s]" } else { "" })
                .draw()
                .map_err(err)?;
            let dt = if trace.len() > 1 {
                trace[1].t - trace[0].t
            } else {
                0.02
            };
            chart
                .draw_series(trace.iter().map(|s| {
                    let c = s.desired_contact[k].clamp(0.0, 1.0);
                    Rectangle::new(
                        [(s.t - dt, 0.5), (s.t, 0.5 + 0.45 * c)],
                        RGBColor(150, 150, 150).filled(),
                    )
                }))
                .map_err(err)?;
            chart
                .draw_series(
                    trace
                        .iter()
                        .filter(|s| s.measured_contact[k])
                        .map(|s| Rectangle::new([(s.t - dt, 0.05), (s.t, 0.45)], BLACK.filled())),
                )
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    written.push(path.display().to_string());

    // Velocity tracking.
    let path = dir.join("velocity.png");
    {
        let root = BitMapBackend::new(&path, (1200, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(
                &format!("{title}: velocity tracking (dashed = command, body frame)"),
                ("sans-serif", 20),
            )
            .map_err(err)?;
        let rows = root.split_evenly((3, 1));
        // (label, measured, commanded)
        type Series = (&'static str, fn(&TraceTick) -> f64, fn(&TraceTick) -> f64);
        let series: [Series; 3] = [
            ("vx [m/s]", |s| s.vx, |s| s.cmd[0] as f64),
            ("vy [m/s]", |s| s.vy, |s| s.cmd[1] as f64),
            ("yaw rate [rad/s]", |s| s.wz, |s| s.cmd[2] as f64),
        ];
        for (area, (name, measured, commanded)) in rows.iter().zip(series) {
            let (lo, hi) = trace.iter().fold((f64::MAX, f64::MIN), |(a, b), s| {
                let (m, c) = (measured(s), commanded(s));
                (a.min(m).min(c), b.max(m).max(c))
            });
            let pad = ((hi - lo) * 0.1).max(0.05);
            let mut chart = ChartBuilder::on(area)
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
                .map_err(err)?;
            chart
                .configure_mesh()
                .y_desc(name)
                .x_desc("t [s]")
                .draw()
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    trace.iter().map(|s| (s.t, measured(s))),
                    &BLUE,
                ))
                .map_err(err)?;
            chart
                .draw_series(DashedLineSeries::new(
                    trace.iter().map(|s| (s.t, commanded(s))),
                    6,
                    4,
                    ShapeStyle::from(&RED).stroke_width(2),
                ))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    written.push(path.display().to_string());

    // Torques, one panel per leg.
    let path = dir.join("torques.png");
    {
        let root = BitMapBackend::new(&path, (1200, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(
                &format!("{title}: joint torques [N·m] (hip, thigh, calf)"),
                ("sans-serif", 20),
            )
            .map_err(err)?;
        let rows = root.split_evenly((4, 1));
        let colors = [RED, BLUE, GREEN];
        for (leg, area) in rows.iter().enumerate() {
            let (lo, hi) = trace.iter().fold((f64::MAX, f64::MIN), |(a, b), s| {
                (0..3).fold((a, b), |(a, b), j| {
                    (a.min(s.torque[3 * leg + j]), b.max(s.torque[3 * leg + j]))
                })
            });
            let pad = ((hi - lo) * 0.1).max(0.5);
            let mut chart = ChartBuilder::on(area)
                .margin(6)
                .x_label_area_size(24)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
                .map_err(err)?;
            chart
                .configure_mesh()
                .y_desc(FEET[leg])
                .draw()
                .map_err(err)?;
            for (j, color) in colors.iter().enumerate() {
                let idx = 3 * leg + j;
                chart
                    .draw_series(LineSeries::new(
                        trace.iter().map(|s| (s.t, s.torque[idx])),
                        color,
                    ))
                    .map_err(err)?
                    .label(JOINTS[idx])
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], *color));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    written.push(path.display().to_string());
    Ok(written)
}

/// A heat map of `values[i][j]` over (xs[i], ys[j]) in [0, 1] (e.g. r_vx over (vx, yaw) commands).
pub fn write_heatmap(
    path: &Path,
    title: &str,
    x_name: &str,
    y_name: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<f64>],
) -> Result<(), String> {
    ensure_font()?;
    if xs.len() < 2
        || ys.len() < 2
        || values.len() != xs.len()
        || values.iter().any(|r| r.len() != ys.len())
    {
        return Err("heat map: need ≥ 2 × 2 values matching the axes".into());
    }
    let root = BitMapBackend::new(path, (800, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let dx = (xs[1] - xs[0]) / 2.0;
    let dy = (ys[1] - ys[0]) / 2.0;
    let (x0, x1) = (xs[0] - dx, xs[xs.len() - 1] + dx);
    let (y0, y1) = (ys[0] - dy, ys[ys.len() - 1] + dy);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_name)
        .y_desc(y_name)
        .draw()
        .map_err(err)?;
    for (i, &x) in xs.iter().enumerate() {
        for (j, &y) in ys.iter().enumerate() {
            let v = values[i][j].clamp(0.0, 1.0);
            let color = ViridisRGB::get_color(v);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x - dx, y - dy), (x + dx, y + dy)],
                    color.filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{v:.2}"),
                    (x - dx * 0.5, y),
                    ("sans-serif", 14)
                        .into_font()
                        .color(if v > 0.6 { &BLACK } else { &WHITE }),
                )))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Panels of the training curves: (title, columns of `log.csv` drawn in it).
const TRAINING_PANELS: &[(&str, &[&str])] = &[
    ("reward per step", &["reward_per_step"]),
    ("episode length [s]", &["episode_s"]),
    (
        "tracking terms [per s, weighted]",
        &["r_tracking_lin_vel", "r_tracking_ang_vel"],
    ),
    (
        "gait terms [per s, weighted]",
        &[
            "r_tracking_contacts_shaped_force",
            "r_tracking_contacts_shaped_vel",
            "r_feet_clearance_cmd_linear",
            "r_raibert_heuristic",
        ],
    ),
    (
        "curriculum coverage (fraction of grid cells)",
        &[
            "coverage_trot",
            "coverage_pronk",
            "coverage_pace",
            "coverage_bound",
        ],
    ),
    ("action std, KL ×10", &["action_std", "kl_x10"]),
    (
        "contact-force score per gait (1 = perfect)",
        &[
            "score_contacts_force_trot",
            "score_contacts_force_pronk",
            "score_contacts_force_pace",
            "score_contacts_force_bound",
        ],
    ),
    (
        "lin-vel score per gait (1 = perfect)",
        &[
            "score_lin_vel_trot",
            "score_lin_vel_pronk",
            "score_lin_vel_pace",
            "score_lin_vel_bound",
        ],
    ),
];

/// `curves.png` from a training `log.csv`: one panel per [`TRAINING_PANELS`] entry, against
/// environment steps.
pub fn write_training_curves(log_csv: &Path, png: &Path) -> Result<(), String> {
    ensure_font()?;
    let text = std::fs::read_to_string(log_csv).map_err(err)?;
    let mut lines = text.lines();
    // A log written under the reference's gait labels is drawn under today's names.
    let header =
        crate::train::curriculum::relabel_log_header(lines.next().ok_or("plot: empty log")?);
    let header: Vec<&str> = header.split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .filter(|r: &Vec<f64>| r.len() == header.len())
        .collect();
    if rows.len() < 2 {
        return Err("plot: fewer than two logged iterations".into());
    }
    // At most ~800 points per line: the picture is the same and the PNG stays small.
    let stride = rows.len().div_ceil(800);
    let rows: Vec<Vec<f64>> = rows.into_iter().step_by(stride).collect();
    let col = |name: &str| -> Option<Vec<f64>> {
        if name == "kl_x10" {
            let k = header.iter().position(|h| *h == "kl")?;
            return Some(rows.iter().map(|r| r[k] * 10.0).collect());
        }
        let k = header.iter().position(|h| *h == name)?;
        Some(rows.iter().map(|r| r[k]).collect())
    };
    let x: Vec<f64> = col("env_steps")
        .ok_or("plot: log has no env_steps")?
        .iter()
        .map(|v| v / 1e6)
        .collect();
    let root = BitMapBackend::new(png, (1000, 1120)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let panels = root.split_evenly((TRAINING_PANELS.len().div_ceil(2), 2));
    let colors = [BLUE, RED, GREEN, MAGENTA];
    for (area, (title, names)) in panels.iter().zip(TRAINING_PANELS) {
        let mut series: Vec<(&str, Vec<f64>)> = names
            .iter()
            .filter_map(|n| col(n).map(|v| (*n, v)))
            .filter(|(_, v)| v.iter().any(|y| y.is_finite() && *y != 0.0))
            .collect();
        // Curricula of gaits that were not trained stay at their initial value: drop flat series
        // when another one moves.
        // (Against the first finite value: per-gait scores are NaN until an interval closes.)
        let moves = |v: &Vec<f64>| {
            let first = v.iter().copied().find(|y| y.is_finite());
            first.is_some_and(|f| v.iter().any(|y| y.is_finite() && (y - f).abs() > 1e-9))
        };
        if series.iter().any(|(_, v)| moves(v)) {
            series.retain(|(_, v)| moves(v));
        } else {
            series.truncate(1);
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, v) in &series {
            for &y in v.iter().filter(|y| y.is_finite()) {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = ((hi - lo) * 0.05)
            .max(0.05 * hi.abs().max(lo.abs()))
            .max(1e-6);
        let mut chart = ChartBuilder::on(area)
            .caption(*title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..x[x.len() - 1].max(1e-6), (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("env steps [M]")
            .draw()
            .map_err(err)?;
        for (k, (name, v)) in series.iter().enumerate() {
            let c = colors[k % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    x.iter()
                        .zip(v)
                        .filter(|(_, y)| y.is_finite())
                        .map(|(a, b)| (*a, *b)),
                    c,
                ))
                .map_err(err)?
                .label(name.trim_start_matches("r_").to_string())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], c));
        }
        if series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}
