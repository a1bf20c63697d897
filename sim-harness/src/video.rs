//! Watching a run: offscreen MuJoCo rendering (EGL; Mesa's software rasteriser on a headless
//! machine) from a camera that follows the trunk, with a caption — time, commanded and measured
//! velocity, gait and the feet's contacts — encoded to an animated GIF as the run goes.
//!
//! Rendering only reads the simulation: a run gives the same metrics with and without a video
//! (tested in `tests/video.rs`).

use crate::sim::RobotSim;
use mujoco_rs::prelude::*;
use mujoco_rs::renderer::MjRenderer;
use plotters::prelude::*;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// What to record.
#[derive(Clone, Debug, PartialEq)]
pub struct VideoConfig {
    pub path: PathBuf,
    pub width: u32,
    pub height: u32,
    /// Frames per second of simulated time (the GIF plays them at `fps × speed`).
    pub fps: f64,
    /// Playback speed: 1 = real time.
    pub speed: f64,
}

impl VideoConfig {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        VideoConfig {
            path: path.into(),
            width: 320,
            height: 240,
            fps: 25.0,
            speed: 1.0,
        }
    }

    fn validate(&self) -> Result<(), String> {
        let ext = self.path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if !ext.eq_ignore_ascii_case("gif") {
            return Err(format!(
                "--video {}: the encoder writes animated GIFs (name the file .gif); MP4 would need ffmpeg",
                self.path.display()
            ));
        }
        if !(16..=640).contains(&self.width) || !(16..=480).contains(&self.height) {
            return Err(
                "video size must be within 16×16 … 640×480 (the model's offscreen buffer)".into(),
            );
        }
        if !(self.fps.is_finite() && (1.0..=50.0).contains(&self.fps)) {
            return Err("video fps must be in [1, 50] (the control rate is 50 Hz)".into());
        }
        if !(self.speed.is_finite() && (0.1..=10.0).contains(&self.speed)) {
            return Err("video speed must be in [0.1, 10]".into());
        }
        Ok(())
    }
}

/// What the caption shows for one frame.
#[derive(Clone, Copy, Debug, Default)]
pub struct Caption<'a> {
    pub t: f64,
    pub cmd_vx: f64,
    pub cmd_wz: f64,
    pub vx: f64,
    pub wz: f64,
    pub gait: &'a str,
    pub freq: f64,
    /// Measured contact per foot, SDK order (FR, FL, RR, RL).
    pub contact: [bool; 4],
    /// Commanded contact probability per foot, SDK order.
    pub desired: [f64; 4],
}

/// Renders frames and appends them to the GIF.
pub struct VideoRecorder {
    config: VideoConfig,
    renderer: MjRenderer,
    encoder: gif::Encoder<BufWriter<File>>,
    /// Control ticks between frames.
    every: u64,
    frames: u64,
    delay_cs: u16,
    render_s: f64,
}

/// Frames and cost of a finished video.
#[derive(Clone, Debug, PartialEq)]
pub struct VideoReport {
    pub path: PathBuf,
    pub frames: u64,
    /// Wall time spent rendering, captioning and encoding [s].
    pub render_s: f64,
}

impl VideoRecorder {
    /// Sets up the offscreen context for `sim`'s model and creates the file.
    pub fn new(sim: &RobotSim, config: VideoConfig, control_dt: f64) -> Result<Self, String> {
        config.validate()?;
        let trunk = sim.trunk_body();
        let mut camera = MjvCamera::new_tracking(trunk);
        camera.distance = 1.6;
        camera.azimuth = 135.0;
        camera.elevation = -20.0;
        // The training model keeps only collision geoms (group 3, hidden by default): show them.
        let opts = MjvOption {
            geomgroup: [1; 6],
            ..MjvOption::default()
        };
        let renderer = MjRenderer::builder()
            .width(config.width)
            .height(config.height)
            .camera(camera)
            .opts(opts)
            .build(sim.model())
            .map_err(|e| {
                format!("offscreen rendering (EGL) unavailable: {e}; install libegl1 libegl-mesa0 libgl1-mesa-dri (scripts/setup-mujoco.sh)")
            })?;
        if let Some(dir) = config.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let file =
            File::create(&config.path).map_err(|e| format!("{}: {e}", config.path.display()))?;
        let mut encoder = gif::Encoder::new(
            BufWriter::new(file),
            config.width as u16,
            config.height as u16,
            &[],
        )
        .map_err(|e| format!("gif: {e}"))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| format!("gif: {e}"))?;
        let every = ((1.0 / config.fps) / control_dt).round().max(1.0) as u64;
        let frame_dt = every as f64 * control_dt;
        // GIF delays are in hundredths of a second.
        let delay_cs = ((frame_dt / config.speed) * 100.0)
            .round()
            .clamp(1.0, 65535.0) as u16;
        Ok(VideoRecorder {
            config,
            renderer,
            encoder,
            every,
            frames: 0,
            delay_cs,
            render_s: 0.0,
        })
    }

    /// Whether control tick `k` gets a frame.
    pub fn wants(&self, k: u64) -> bool {
        k.is_multiple_of(self.every)
    }

    /// Renders the current state with `caption` and appends it.
    pub fn frame(&mut self, sim: &mut RobotSim, caption: &Caption) -> Result<(), String> {
        let t0 = std::time::Instant::now();
        let (w, h) = (self.config.width, self.config.height);
        // 5 bits per channel: the shaded scene loses nothing visible, and the GIF's LZW finds
        // far longer runs.
        let mut rgb: Vec<u8> = sim
            .render(&mut self.renderer)?
            .iter()
            .map(|c| c & 0xF8)
            .collect();
        draw_caption(&mut rgb, w, h, caption)?;
        let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 20);
        frame.delay = self.delay_cs;
        self.encoder
            .write_frame(&frame)
            .map_err(|e| format!("gif: {e}"))?;
        self.frames += 1;
        self.render_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    pub fn finish(self) -> Result<VideoReport, String> {
        let path = self.config.path.clone();
        let mut out = self.encoder.into_inner().map_err(|e| format!("gif: {e}"))?;
        std::io::Write::flush(&mut out).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(VideoReport {
            path,
            frames: self.frames,
            render_s: self.render_s,
        })
    }
}

/// The caption band at the top and the contact boxes at the bottom, drawn into the frame.
fn draw_caption(rgb: &mut [u8], w: u32, h: u32, c: &Caption) -> Result<(), String> {
    crate::plot::ensure_font()?;
    let err = |e: DrawingAreaErrorKind<_>| format!("caption: {e}");
    let root = BitMapBackend::with_buffer(rgb, (w, h)).into_drawing_area();
    // Laid out for 320 px wide, scaled with the frame.
    let scale = f64::from(w) / 320.0;
    let px = |x: f64| (x * scale).round() as i32;
    let band = RGBAColor(0, 0, 0, 0.55);
    root.draw(&Rectangle::new(
        [(0, 0), (w as i32, px(30.0))],
        band.filled(),
    ))
    .map_err(err)?;
    let style = ("sans-serif", 11.0 * scale).into_font().color(&WHITE);
    root.draw(&Text::new(
        format!("t {:5.1} s  {} {:.1} Hz", c.t, c.gait, c.freq),
        (px(4.0), px(2.0)),
        style.clone(),
    ))
    .map_err(err)?;
    root.draw(&Text::new(
        format!(
            "vx {:+.2} / {:+.2} m/s  yaw {:+.2} / {:+.2} rad/s",
            c.cmd_vx, c.vx, c.cmd_wz, c.wz
        ),
        (px(4.0), px(15.0)),
        style.clone(),
    ))
    .map_err(err)?;
    // Feet, SDK order: grey fill = commanded stance probability, white frame = in contact.
    let names = crate::sim::FEET;
    let y0 = h as i32 - px(22.0);
    for k in 0..4 {
        let x0 = px(4.0 + k as f64 * 30.0);
        let (x1, y1) = (x0 + px(26.0), y0 + px(18.0));
        let g = (c.desired[k].clamp(0.0, 1.0) * 200.0) as u8;
        root.draw(&Rectangle::new(
            [(x0, y0), (x1, y1)],
            RGBColor(g, g, g).filled(),
        ))
        .map_err(err)?;
        if c.contact[k] {
            root.draw(&Rectangle::new([(x0, y0), (x1, y1)], WHITE.stroke_width(2)))
                .map_err(err)?;
        }
        root.draw(&Text::new(
            names[k],
            (x0 + px(6.0), y0 + px(3.0)),
            ("sans-serif", 10.0 * scale).into_font().color(&RED),
        ))
        .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Frames of a GIF, decoded to RGBA (for tests and checks): (width, height, frames).
pub fn read_gif(path: &Path) -> Result<(u16, u16, Vec<Vec<u8>>), String> {
    let file = File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(file).map_err(|e| format!("gif: {e}"))?;
    let (w, h) = (dec.width(), dec.height());
    let mut frames = Vec::new();
    while let Some(f) = dec.read_next_frame().map_err(|e| format!("gif: {e}"))? {
        frames.push(f.buffer.to_vec());
    }
    Ok((w, h, frames))
}
