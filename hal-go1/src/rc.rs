//! The Go1 remote (as the bridge forwards it in `rc_command`) → WTW commands and button events,
//! with the reference deploy's operator-visible behaviour (`deploy-and-rc.md` § 4–6) and its
//! known flaws fixed deliberately:
//!
//! - **F2** body height: 0.3·lx is clamped to the trained [−0.25, 0.15] m (stick feel kept).
//! - **F3** lateral velocity keeps the reference's double scaling (±0.36 m/s) by default;
//!   [`RcConfig::lateral_scale`] exposes it.
//! - **F12** L1/R1 mode changes are reported as events, so the runner can log and show them.
//! - Buttons already held when the first rc message arrives do not count as presses (a stuck or
//!   held R2 at start-up must not start the robot); a press is a released→pressed edge.
//! - A NaN stick reads as centred and an out-of-range one (±∞ included) is clamped to ±1, and
//!   both are flagged, instead of sending NaN commands.

use crate::lcm::RcCommand;
use wtw_core::types::Command;

/// Scales and options of the mapping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RcConfig {
    /// vx = x_scale·ly [m/s] (reference 3.5).
    pub x_scale: f32,
    /// ωz = −yaw_scale·rx [rad/s] (reference 5.0).
    pub yaw_scale: f32,
    /// vy = lateral_scale·lx in left mode 1 (reference 0.6·0.6 = 0.36, flaw F3, kept).
    pub lateral_scale: f32,
    /// Body height range the stick is clamped into [m] (trained range, flaw F2).
    pub height_range: (f32, f32),
}

impl Default for RcConfig {
    fn default() -> Self {
        RcConfig {
            x_scale: 3.5,
            yaw_scale: 5.0,
            lateral_scale: 0.36,
            height_range: (-0.25, 0.15),
        }
    }
}

/// What L1 selects for the left stick's horizontal axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LeftMode {
    BodyHeight,
    LateralVelocity,
    StanceWidth,
}

/// What R1 selects for the right stick's vertical axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RightMode {
    StepFrequency,
    FootswingHeight,
    BodyPitch,
}

impl LeftMode {
    fn next(self) -> Self {
        match self {
            LeftMode::BodyHeight => LeftMode::LateralVelocity,
            LeftMode::LateralVelocity => LeftMode::StanceWidth,
            LeftMode::StanceWidth => LeftMode::BodyHeight,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            LeftMode::BodyHeight => "body_height",
            LeftMode::LateralVelocity => "lat_vel",
            LeftMode::StanceWidth => "stance_width",
        }
    }
}

impl RightMode {
    fn next(self) -> Self {
        match self {
            RightMode::StepFrequency => RightMode::FootswingHeight,
            RightMode::FootswingHeight => RightMode::BodyPitch,
            RightMode::BodyPitch => RightMode::StepFrequency,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            RightMode::StepFrequency => "step_frequency",
            RightMode::FootswingHeight => "footswing_height",
            RightMode::BodyPitch => "body_pitch",
        }
    }
}

/// The gait preset the bridge's latched `mode` selects (A/B/X/Y; d-pad and anything else: trot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gait {
    Trot,
    Pronk,
    Bound,
    Pace,
}

impl Gait {
    pub fn from_mode(mode: i16) -> Gait {
        match mode {
            1 => Gait::Pronk,
            2 => Gait::Bound,
            3 => Gait::Pace,
            _ => Gait::Trot,
        }
    }
    /// (θ1, θ2, θ3); the duration is 0.5 for all.
    pub fn offsets(self) -> (f32, f32, f32) {
        match self {
            Gait::Trot => (0.5, 0.0, 0.0),
            Gait::Pronk => (0.0, 0.0, 0.0),
            Gait::Bound => (0.0, 0.5, 0.0),
            Gait::Pace => (0.0, 0.0, 0.5),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Gait::Trot => "trot",
            Gait::Pronk => "pronk",
            Gait::Bound => "bound",
            Gait::Pace => "pace",
        }
    }
}

/// Button presses (released → pressed edges) and mode changes seen in one rc update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RcEvents {
    pub r2: bool,
    pub l2: bool,
    pub l1: bool,
    pub r1: bool,
    pub left_mode_changed: bool,
    pub right_mode_changed: bool,
    /// A stick value was NaN/Inf or outside ±1 and was sanitised.
    pub bad_stick: bool,
    /// A d-pad button was pressed: the bridge's latched `mode` changed to 4..7 (up, right,
    /// down, left → 0..3). The bridge latches the last button, so pressing the same d-pad
    /// button twice in a row is one press; any other button in between re-arms it.
    pub dpad: Option<u8>,
}

/// Raw bumper states, from the bridge's field assignment (`lcm-protocol.md` § 3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Bumpers {
    r2: bool,
    l2: bool,
    l1: bool,
    r1: bool,
}

impl Bumpers {
    fn of(rc: &RcCommand) -> Bumpers {
        Bumpers {
            r2: rc.right_lower_right_switch != 0,
            l2: rc.left_lower_left_switch != 0,
            l1: rc.left_upper_switch != 0,
            r1: rc.right_upper_switch != 0,
        }
    }
}

/// Stateful mapper: stick modes and edge detection live here.
#[derive(Clone, Debug)]
pub struct RcMapper {
    config: RcConfig,
    left_mode: LeftMode,
    right_mode: RightMode,
    previous: Option<Bumpers>,
    latest: RcCommand,
}

/// NaN reads as a centred stick; anything beyond ±1 (±∞ included) is clamped.
fn sanitize(x: f32, bad: &mut bool) -> f32 {
    if x.is_nan() {
        *bad = true;
        0.0
    } else if x.abs() > 1.0 {
        *bad = true;
        x.clamp(-1.0, 1.0)
    } else {
        x
    }
}

impl RcMapper {
    pub fn new(config: RcConfig) -> Self {
        RcMapper {
            config,
            left_mode: LeftMode::BodyHeight,
            right_mode: RightMode::StepFrequency,
            previous: None,
            latest: RcCommand::default(),
        }
    }

    pub fn left_mode(&self) -> LeftMode {
        self.left_mode
    }
    pub fn right_mode(&self) -> RightMode {
        self.right_mode
    }
    pub fn gait(&self) -> Gait {
        Gait::from_mode(self.latest.mode)
    }

    /// Takes one rc message: detects presses, cycles L1/R1 modes, remembers the sticks.
    pub fn update(&mut self, rc: &RcCommand) -> RcEvents {
        let now = Bumpers::of(rc);
        let mut ev = RcEvents::default();
        if let Some(prev) = self.previous {
            ev.r2 = now.r2 && !prev.r2;
            ev.l2 = now.l2 && !prev.l2;
            ev.l1 = now.l1 && !prev.l1;
            ev.r1 = now.r1 && !prev.r1;
        }
        if self.previous.is_some() && rc.mode != self.latest.mode && (4..=7).contains(&rc.mode) {
            ev.dpad = Some((rc.mode - 4) as u8);
        }
        self.previous = Some(now);
        if ev.l1 {
            self.left_mode = self.left_mode.next();
            ev.left_mode_changed = true;
        }
        if ev.r1 {
            self.right_mode = self.right_mode.next();
            ev.right_mode_changed = true;
        }
        self.latest = *rc;
        let mut bad = false;
        for x in rc.left_stick.iter().chain(&rc.right_stick) {
            sanitize(*x, &mut bad);
        }
        ev.bad_stick = bad;
        ev
    }

    /// Forgets the stick positions (all four axes read 0 until the next message): what the
    /// runner does when the rc stream is lost. Modes, gait and button state are kept.
    pub fn centre_sticks(&mut self) {
        self.latest.left_stick = [0.0; 2];
        self.latest.right_stick = [0.0; 2];
    }

    /// The command for the latest sticks, modes and gait (SI units, unscaled).
    pub fn command(&self) -> Command {
        let c = &self.config;
        let mut bad = false;
        let lx = sanitize(self.latest.left_stick[0], &mut bad);
        let ly = sanitize(self.latest.left_stick[1], &mut bad);
        let rx = sanitize(self.latest.right_stick[0], &mut bad);
        let ry = sanitize(self.latest.right_stick[1], &mut bad);
        let mut cmd = Command::IDLE_TROT;
        cmd.vx = c.x_scale * ly;
        cmd.yaw_rate = -c.yaw_scale * rx;
        match self.left_mode {
            LeftMode::BodyHeight => {
                cmd.body_height = (0.3 * lx).clamp(c.height_range.0, c.height_range.1)
            }
            LeftMode::LateralVelocity => cmd.vy = c.lateral_scale * lx,
            LeftMode::StanceWidth => cmd.stance_width = 0.275 + 0.175 * lx,
        }
        match self.right_mode {
            RightMode::StepFrequency => cmd.frequency = (1.0 + ry) / 2.0 * (4.0 - 2.0) + 2.0,
            RightMode::FootswingHeight => cmd.footswing_height = ry.max(0.0) * 0.32 + 0.03,
            RightMode::BodyPitch => cmd.pitch = -0.4 * ry,
        }
        let (p, o, b) = self.gait().offsets();
        cmd.phase = p;
        cmd.offset = o;
        cmd.bound = b;
        cmd.duration = 0.5;
        cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rc() -> RcCommand {
        RcCommand::default()
    }

    #[test]
    fn idle_remote_gives_the_reference_idle_command() {
        let mut m = RcMapper::new(RcConfig::default());
        m.update(&rc());
        assert_eq!(m.command(), Command::IDLE_TROT);
    }

    #[test]
    fn stick_signs_and_scales_match_the_reference() {
        let mut m = RcMapper::new(RcConfig::default());
        let mut r = rc();
        r.left_stick = [0.0, 1.0];
        r.right_stick = [0.5, 1.0];
        m.update(&r);
        let c = m.command();
        assert_eq!(c.vx, 3.5);
        assert_eq!(c.yaw_rate, -2.5, "positive rx turns clockwise");
        assert_eq!(c.frequency, 4.0);
        r.right_stick = [0.0, -1.0];
        m.update(&r);
        assert_eq!(m.command().frequency, 2.0);
    }

    #[test]
    fn body_height_is_clamped_to_the_trained_range() {
        let mut m = RcMapper::new(RcConfig::default());
        let mut r = rc();
        r.left_stick = [1.0, 0.0];
        m.update(&r);
        assert_eq!(m.command().body_height, 0.15, "reference would send +0.30");
        r.left_stick = [-1.0, 0.0];
        m.update(&r);
        assert_eq!(m.command().body_height, -0.25);
        r.left_stick = [0.5, 0.0];
        m.update(&r);
        assert!((m.command().body_height - 0.15).abs() < 1e-6);
        r.left_stick = [0.2, 0.0];
        m.update(&r);
        assert!((m.command().body_height - 0.06).abs() < 1e-6);
    }

    fn press(m: &mut RcMapper, set: impl Fn(&mut RcCommand)) -> RcEvents {
        let mut r = m.latest;
        set(&mut r);
        let ev = m.update(&r);
        let mut released = r;
        released.left_upper_switch = 0;
        released.right_upper_switch = 0;
        released.left_lower_left_switch = 0;
        released.right_lower_right_switch = 0;
        m.update(&released);
        ev
    }

    #[test]
    fn l1_and_r1_cycle_modes_in_reference_order() {
        let mut m = RcMapper::new(RcConfig::default());
        m.update(&rc());
        let mut r = rc();
        r.left_stick = [1.0, 0.0];
        r.right_stick = [0.0, 1.0];
        m.update(&r);
        assert!(press(&mut m, |r| r.left_upper_switch = 1).left_mode_changed);
        assert_eq!(m.left_mode(), LeftMode::LateralVelocity);
        assert!((m.command().vy - 0.36).abs() < 1e-6, "F3 kept: ±0.36 m/s");
        assert_eq!(
            m.command().body_height,
            0.0,
            "unselected commands fall back to defaults"
        );
        press(&mut m, |r| r.left_upper_switch = 1);
        assert_eq!(m.left_mode(), LeftMode::StanceWidth);
        assert!((m.command().stance_width - 0.45).abs() < 1e-6);
        press(&mut m, |r| r.left_upper_switch = 1);
        assert_eq!(m.left_mode(), LeftMode::BodyHeight);

        press(&mut m, |r| r.right_upper_switch = 1);
        assert_eq!(m.right_mode(), RightMode::FootswingHeight);
        assert!((m.command().footswing_height - 0.35).abs() < 1e-6);
        assert_eq!(m.command().frequency, 3.0);
        press(&mut m, |r| r.right_upper_switch = 1);
        assert_eq!(m.right_mode(), RightMode::BodyPitch);
        assert!((m.command().pitch + 0.4).abs() < 1e-6, "pitch = −0.4·ry");
        press(&mut m, |r| r.right_upper_switch = 1);
        assert_eq!(m.right_mode(), RightMode::StepFrequency);
    }

    #[test]
    fn a_held_button_is_one_press_and_a_button_held_at_start_is_none() {
        let mut m = RcMapper::new(RcConfig::default());
        let mut held = rc();
        held.right_lower_right_switch = 1;
        assert!(
            !m.update(&held).r2,
            "held before the first message: not a press"
        );
        assert!(!m.update(&held).r2);
        assert!(!m.update(&rc()).r2);
        assert!(m.update(&held).r2, "released then pressed: a press");
        assert!(!m.update(&held).r2, "still held: no second press");
        let mut l2 = rc();
        l2.left_lower_left_switch = 1;
        m.update(&rc());
        assert!(m.update(&l2).l2);
    }

    #[test]
    fn gait_buttons_select_presets_and_dpad_trots() {
        let mut m = RcMapper::new(RcConfig::default());
        for (mode, gait, offsets) in [
            (0, Gait::Trot, (0.5, 0.0, 0.0)),
            (1, Gait::Pronk, (0.0, 0.0, 0.0)),
            (2, Gait::Bound, (0.0, 0.5, 0.0)),
            (3, Gait::Pace, (0.0, 0.0, 0.5)),
            (4, Gait::Trot, (0.5, 0.0, 0.0)),
            (7, Gait::Trot, (0.5, 0.0, 0.0)),
            (-3, Gait::Trot, (0.5, 0.0, 0.0)),
        ] {
            m.update(&RcCommand { mode, ..rc() });
            assert_eq!(m.gait(), gait);
            let c = m.command();
            assert_eq!(
                (c.phase, c.offset, c.bound, c.duration),
                (offsets.0, offsets.1, offsets.2, 0.5)
            );
        }
    }

    #[test]
    fn non_finite_sticks_become_zero_and_are_flagged() {
        let mut m = RcMapper::new(RcConfig::default());
        let mut r = rc();
        r.left_stick = [f32::NAN, f32::INFINITY];
        r.right_stick = [-7.0, 0.0];
        assert!(m.update(&r).bad_stick);
        let c = m.command();
        assert_eq!(c.vx, 3.5, "+inf clamps to full stick");
        assert_eq!(c.body_height, 0.0, "NaN reads as centred");
        assert_eq!(c.yaw_rate, 5.0);
        assert!(c.to_array().iter().all(|v| v.is_finite()));
    }
}
