//! `wtw-sim run --viewer`: MuJoCo's interactive viewer (mujoco-rs, a winit window with OpenGL),
//! synced with the run each control period and paced at real time. Where there is no display
//! it fails with one line instead of a backtrace, before the run starts.

use crate::sim::RobotSim;

/// Why a viewer cannot open here, if it cannot: no display named in the environment.
pub fn no_display_reason() -> Option<String> {
    let set = |k: &str| std::env::var_os(k).is_some_and(|v| !v.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") {
        None
    } else {
        Some(
            "--viewer needs a display (DISPLAY and WAYLAND_DISPLAY are unset); on a headless machine use --video FILE.gif"
                .into(),
        )
    }
}

#[cfg(feature = "viewer")]
pub use imp::Viewer;

#[cfg(feature = "viewer")]
mod imp {
    use super::*;
    use mujoco_rs::viewer::MjViewer;
    use std::time::{Duration, Instant};

    /// An open viewer window and the real-time clock it is paced by.
    pub struct Viewer {
        viewer: MjViewer,
        start: Instant,
        frames: u64,
    }

    impl Viewer {
        pub fn open(sim: &RobotSim) -> Result<Self, String> {
            if let Some(why) = no_display_reason() {
                return Err(why);
            }
            let viewer = MjViewer::builder()
                .window_name("wtw-sim: Go1 under the core controller")
                .build_passive(sim.model())
                .map_err(|e| format!("--viewer: the window could not open: {e}"))?;
            Ok(Viewer {
                viewer,
                start: Instant::now(),
                frames: 0,
            })
        }

        /// False once the user has closed the window.
        pub fn running(&self) -> bool {
            self.viewer.running()
        }

        /// Shows the state at simulated time `t` [s], no earlier than `t` after the start.
        pub fn show(&mut self, sim: &mut RobotSim, t: f64) -> Result<(), String> {
            let due = self.start + Duration::from_secs_f64(t.max(0.0));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            sim.sync_viewer(&mut self.viewer)?;
            self.viewer.render().map_err(|e| format!("--viewer: {e}"))?;
            self.frames += 1;
            Ok(())
        }

        pub fn frames(&self) -> u64 {
            self.frames
        }
    }
}

/// Without the `viewer` feature: a clear error.
#[cfg(not(feature = "viewer"))]
pub struct Viewer;

#[cfg(not(feature = "viewer"))]
impl Viewer {
    pub fn open(_: &RobotSim) -> Result<Self, String> {
        Err(no_display_reason().unwrap_or_else(|| {
            "--viewer: this wtw-sim was built without the `viewer` feature".into()
        }))
    }
    pub fn running(&self) -> bool {
        false
    }
    pub fn show(&mut self, _: &mut RobotSim, _: f64) -> Result<(), String> {
        Ok(())
    }
    pub fn frames(&self) -> u64 {
        0
    }
}
