//! Every training setting in one place (cleanrl style): a JSON file maps onto [`TrainConfig`];
//! a missing key takes the value below, an unknown key is an error. The defaults are the
//! reference code's (`../shared/spec/training.md`, the `parameters.pkl` column) except where a
//! comment says otherwise; `configs/small.json` is the reduced 2-core configuration.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub seed: u64,
    pub env: EnvConfig,
    pub commands: CommandConfig,
    pub curriculum: CurriculumConfig,
    pub rewards: RewardConfig,
    pub domain_rand: DomainRandConfig,
    pub network: NetworkConfig,
    pub ppo: PpoConfig,
    pub run: RunSettings,
    pub kickstart: KickstartConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 1,
            env: EnvConfig::default(),
            commands: CommandConfig::default(),
            curriculum: CurriculumConfig::default(),
            rewards: RewardConfig::default(),
            domain_rand: DomainRandConfig::default(),
            network: NetworkConfig::default(),
            ppo: PpoConfig::default(),
            run: RunSettings::default(),
            kickstart: KickstartConfig::default(),
        }
    }
}

/// Kickstarting (Schmitt et al. 2018, "Kickstarting deep reinforcement learning"): per gait a
/// teacher, a finished training run that learned that gait alone, and a distillation loss
/// coef · Σ_j (μ_j − μ_teacher,j)², averaged over the rows, that pulls the policy's mean towards
/// the teacher of each row's gait while PPO goes on. Why: one policy trained on all four gaits
/// learns one rhythm and plays it for every gait command (docs/training.md, "Trot and pace hop"),
/// while one gait alone is learned in a few million steps; the teachers' answers tell the shared
/// policy apart what the gaits need, which the small batch's policy gradient does not. Not in the
/// reference. Off (no teachers) by default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KickstartConfig {
    /// Per gait (pronk, trot, bound, pace, as `curriculum::GAITS`): the folder of a training
    /// run whose checkpoint teaches it (same network settings as this config), or "" for none
    /// (no loss on its rows).
    pub teachers: [String; 4],
    /// The loss's weight at iteration 0.
    pub coef: f64,
    /// The weight falls linearly to 0 at this iteration (0: it stays at `coef`).
    pub decay_iterations: u64,
    /// Per gait a multiplier of the weight (absent: 1 each), so one teacher can pull harder
    /// than another: the turning teacher for trot against the bound's light hold (leg K7).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gait_coef: Option<[f64; 4]>,
    /// [gain, base_m, lead_s] or [gain, base_m, lead_s, lower_gain]: every teacher's means
    /// with the swinging feet raised by gain × (footswing − base_m) at mid-swing (a command
    /// under base_m: lowered by lower_gain × its shortfall, 0 without), read lead_s ahead of
    /// the clock (`swing_lift::SwingLift`). Why: the campaign's policies swing 7–9 cm whatever
    /// the footswing command (legs K33–K35). Absent: the teachers' own means.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub swing_lift: Option<Vec<f64>>,
    /// Every teacher's means with all four feet lowered by this × the body-height command
    /// (a negative command raises them), and the teachers reading that command as 0
    /// (`swing_lift::SwingLift`). Why: no export has followed body height (legs K14–K16), and
    /// the teachers were trained at height 0 only. Absent: no height lift.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height_lift: Option<f64>,
    /// The height lift's body height follows the command at most this fast [m/s], from 0 at
    /// every reset (`Collector`'s per-env teacher height). Why: flown, the height-lifted
    /// teacher fell within 0.8 s at a −0.15 m command: a reset or a resample asks the whole
    /// change at once. Absent: the command at once (legs K40–K41). Needs `height_lift`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height_rate: Option<f64>,
    /// A diagnostic: the rollout flies each teacher's (lifted) means with the student's
    /// noise, so the log scores the teacher, term by term, in the training envs. The
    /// learner's update is then off-policy, so the learning rate, its bounds and the
    /// adaptation module's must be pinned (at most 1e-5). Why: whether a lifted teacher walks well is what its student will copy.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub teacher_acts: bool,
}

impl KickstartConfig {
    /// The multiplier of gait `g`'s loss (`gait_coef`, 1 without).
    pub fn gait_weight(&self, g: usize) -> f64 {
        self.gait_coef
            .map_or(1.0, |w| w.get(g).copied().unwrap_or(1.0))
    }

    /// The loss's weight at `iteration` (0 without teachers).
    pub fn coef_at(&self, iteration: u64) -> f64 {
        if self.teachers.iter().all(|t| t.is_empty()) {
            return 0.0;
        }
        if self.decay_iterations == 0 {
            return self.coef;
        }
        self.coef * (1.0 - iteration as f64 / self.decay_iterations as f64).max(0.0)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Simulated robots stepped in parallel (reference 4000).
    pub num_envs: usize,
    /// Episode length in control steps (20 s).
    pub episode_steps: u32,
    /// Start the first episodes at random lengths (`init_at_random_ep_len`).
    pub random_initial_episode_length: bool,
    /// Target lag [s]: 6 physics steps in the reference.
    pub action_delay_s: f64,
    /// "pd" (kp 20, kd 0.5, the deploy's law) or "net" (the WTW actuator network, as trained).
    pub actuator: String,
    /// The share of the environments that run the drivers' PD law (kp 20, kd 0.5) in place of
    /// `actuator`: the first round(pd_fraction × num_envs) of them, for the whole run. The two
    /// actuator models the harness evaluates under become a domain randomisation, so the policy
    /// meets both in training (exports that ran every gait-switching scenario under the
    /// actuator network fell in them under PD; docs/training.md, leg K24). 0 (the reference):
    /// every environment runs `actuator`. The export records `actuator` as its training
    /// condition.
    pub pd_fraction: f64,
    /// Terminate below this base height [m].
    pub terminal_body_height: f64,
    /// Terminate beyond this roll/pitch [rad]. The reference has none (falls end by trunk
    /// contact); this is the core controller's tilt trip, which would stop the tick anyway.
    pub terminal_tilt: f64,
    /// Observation noise, standard deviations of the sensor values (Gaussian; the reference
    /// draws uniform ±a, std a/√3): roll/pitch [rad], joint angle [rad], joint rate [rad/s].
    pub noise_rpy: f64,
    pub noise_q: f64,
    pub noise_qd: f64,
    /// Reset randomisation: joints = default × U[1 − s, 1 + s], base velocity U[±v].
    pub reset_joint_scale: f64,
    pub reset_base_velocity: f64,
    /// Physics model: "training" (pyramidal friction cone, solver tolerance 1e-6; its gap to
    /// the full model on one policy is in docs/training.md) or "full" (what evaluation runs on).
    pub physics: crate::model::PhysicsModel,
    /// The trunk's centre of mass at the trunk origin, as the reference trainer has it (it sets
    /// the COM to its displacement, zero when not randomised); false keeps the URDF's
    /// (11.6, 4.4, 0.1) mm, what the evaluation model has.
    pub trunk_com_at_origin: bool,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            num_envs: 4000,
            episode_steps: 1001,
            random_initial_episode_length: true,
            action_delay_s: 0.03,
            actuator: "net".into(),
            pd_fraction: 0.0,
            terminal_body_height: 0.05,
            terminal_tilt: 1.0,
            noise_rpy: 0.05 / 3f64.sqrt(),
            noise_q: 0.01 / 3f64.sqrt(),
            noise_qd: 1.5 / 3f64.sqrt(),
            reset_joint_scale: 0.5,
            reset_base_velocity: 0.5,
            physics: crate::model::PhysicsModel::Training,
            trunk_com_at_origin: true,
        }
    }
}

/// Ranges of the commands that are not on the curriculum grid (policy units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    pub vy: [f64; 2],
    pub body_height: [f64; 2],
    pub frequency: [f64; 2],
    pub duration: [f64; 2],
    pub footswing_height: [f64; 2],
    pub pitch: [f64; 2],
    pub roll: [f64; 2],
    pub stance_width: [f64; 2],
    pub stance_length: [f64; 2],
    pub aux_reward: [f64; 2],
    /// Probability of each gait category: pronk, trot, bound, pace (`curriculum::GAITS`, named
    /// by the gait produced; the reference's code labels the last two the other way round, and
    /// trains ¼ each).
    pub gait_weights: [f64; 4],
    /// Commands are resampled every this many steps (10 s).
    pub resample_steps: u32,
    /// |(vx, vy)| at or below this is set to 0.
    pub small_velocity: f64,
    /// Share of commands that ask the robot to step in place on its gait clock: vx = vy = ωz = 0,
    /// the behaviour commands as sampled. Without it a zero command is rare (only |(vx, vy)| ≤
    /// `small_velocity` with ωz ≈ 0), and the policies creep forward at one (issue 12's
    /// zero-command goal). Their intervals belong to no (vx, ωz) cell, so they grade no curriculum
    /// and are left out of the log's per-gait scores. 0 (the reference) draws nothing extra.
    pub stand_fraction: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            vy: [-0.6, 0.6],
            body_height: [-0.25, 0.15],
            frequency: [2.0, 4.0],
            duration: [0.5, 0.5],
            footswing_height: [0.03, 0.35],
            pitch: [-0.4, 0.4],
            roll: [0.0, 0.0],
            stance_width: [0.10, 0.45],
            stance_length: [0.35, 0.45],
            aux_reward: [0.0, 0.01],
            gait_weights: [0.25; 4],
            resample_steps: 500,
            small_velocity: 0.2,
            stand_fraction: 0.0,
        }
    }
}

/// The per-gait grid curriculum over (vx, ωz).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurriculumConfig {
    pub vx_limit: f64,
    pub yaw_limit: f64,
    pub bins: usize,
    pub initial_vx: f64,
    pub initial_yaw: f64,
    /// Success thresholds (mean per-step value of the term, as a fraction of its maximum).
    pub threshold_lin_vel: f64,
    pub threshold_ang_vel: f64,
    pub threshold_contacts_force: f64,
    pub threshold_contacts_vel: f64,
    /// Weight added to a successful cell and to each cell of its 3 × 3 neighbourhood.
    pub step: f64,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        CurriculumConfig {
            vx_limit: 5.0,
            yaw_limit: 5.0,
            bins: 21,
            initial_vx: 1.0,
            initial_yaw: 1.0,
            threshold_lin_vel: 0.8,
            threshold_ang_vel: 0.7,
            threshold_contacts_force: 0.9,
            threshold_contacts_vel: 0.9,
            step: 0.2,
        }
    }
}

/// Reward scales (before × dt). Zero disables a term.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    pub tracking_lin_vel: f64,
    pub tracking_ang_vel: f64,
    pub lin_vel_z: f64,
    pub ang_vel_xy: f64,
    pub torques: f64,
    pub dof_vel: f64,
    pub dof_acc: f64,
    pub action_rate: f64,
    pub collision: f64,
    pub dof_pos_limits: f64,
    pub jump: f64,
    pub tracking_contacts_shaped_force: f64,
    pub tracking_contacts_shaped_vel: f64,
    pub feet_slip: f64,
    pub feet_clearance_cmd_linear: f64,
    pub action_smoothness_1: f64,
    pub action_smoothness_2: f64,
    pub raibert_heuristic: f64,
    pub orientation_control: f64,
    /// r = r⁺·exp(r⁻/σ).
    pub sigma_rew_neg: f64,
    /// Soft joint limits: this fraction of the span about its midpoint.
    pub soft_dof_pos_limit: f64,
    /// Nominal base height for the body-height command [m].
    pub base_height_target: f64,
    /// σ of the velocity-tracking kernels exp(−err²/σ) in a standing interval
    /// (`commands.stand_fraction`). The reference's 0.25 (the default) is flat near a zero
    /// command: 0.986 of its maximum at 0.06 m/s of creep. Other intervals keep 0.25.
    pub standing_tracking_sigma: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            tracking_lin_vel: 1.0,
            tracking_ang_vel: 0.5,
            lin_vel_z: -0.02,
            ang_vel_xy: -0.001,
            torques: -1e-4,
            dof_vel: -1e-4,
            dof_acc: -2.5e-7,
            action_rate: -0.01,
            collision: -5.0,
            dof_pos_limits: -10.0,
            jump: 10.0,
            tracking_contacts_shaped_force: 4.0,
            tracking_contacts_shaped_vel: 4.0,
            feet_slip: -0.04,
            feet_clearance_cmd_linear: -30.0,
            action_smoothness_1: -0.1,
            action_smoothness_2: -0.1,
            raibert_heuristic: -10.0,
            orientation_control: -5.0,
            sigma_rew_neg: 0.02,
            soft_dof_pos_limit: 0.9,
            base_height_target: 0.30,
            standing_tracking_sigma: super::rewards::TRACKING_SIGMA,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomainRandConfig {
    /// Robot friction coefficient, per env at creation. MuJoCo takes the larger of two geoms'
    /// coefficients where PhysX averages them, so the ground is set to (μ + 1)/2.
    pub friction: [f64; 2],
    /// Restitution has no MuJoCo equivalent for these soft contacts; the value is drawn and
    /// observed by the critic (as in the reference) but does not change the physics.
    pub restitution: [f64; 2],
    pub added_mass: [f64; 2],
    pub motor_strength: [f64; 2],
    pub motor_offset: [f64; 2],
    /// Motor strength/offset are redrawn every this many steps of episode time.
    pub motor_resample_steps: u32,
    /// Gravity offset per axis [m/s²], one draw for all envs every `gravity_interval` global
    /// steps, back to zero `gravity_duration` steps later.
    pub gravity_offset: [f64; 2],
    pub gravity_interval: u64,
    pub gravity_duration: u64,
}

impl Default for DomainRandConfig {
    fn default() -> Self {
        DomainRandConfig {
            friction: [0.1, 3.0],
            restitution: [0.0, 0.4],
            added_mass: [-1.0, 3.0],
            motor_strength: [0.9, 1.1],
            motor_offset: [-0.02, 0.02],
            motor_resample_steps: 201,
            gravity_offset: [-2.0, 2.0],
            gravity_interval: 401,
            gravity_duration: 397,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkConfig {
    /// Frames of 70-value history (policy input = frames × 70). With `actor_hidden` and
    /// `adaptation_hidden` it must be one of [`DEPLOYABLE_SHAPES`]: the trainer exports only
    /// what every loader (the core's `AnyShape`: wtw-sim, wtw-go1, the C ABI, firmware) loads.
    pub history_frames: usize,
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    pub adaptation_hidden: Vec<usize>,
    pub init_std: f64,
    /// The adaptation module also estimates the body velocity (the paper's estimator; the
    /// published module estimates friction and restitution only), taught by regression on the
    /// simulator's, which the critic sees too: the policy observes no velocity and the
    /// campaign's exports creep at a zero command. Exported as the core's `Small15Vel` shape
    /// (15 frames only). Off by default.
    pub estimate_body_velocity: bool,
}

impl NetworkConfig {
    /// Values of privileged observation: the adaptation module's output and the critic's extra
    /// input (`train::env::PRIVILEGED_LEN`, or `PRIVILEGED_WITH_VELOCITY`).
    pub fn privileged_len(&self) -> usize {
        if self.estimate_body_velocity {
            crate::train::env::PRIVILEGED_WITH_VELOCITY
        } else {
            crate::train::env::PRIVILEGED_LEN
        }
    }
}

/// The exportable (history frames, actor hidden sizes, adaptation hidden sizes): the core's
/// fixed-size policy types (`wtw_core::policy::AnyShape`): `Small` (`small.json`), `Small15`
/// (`gaits.json`) and the published WTW shape (`full.json`). The critic is not exported and is
/// free. A new shape is a new fixed-size type in the core first.
pub const DEPLOYABLE_SHAPES: [(usize, &[usize], &[usize]); 3] = [
    (5, &[128, 128, 64], &[64, 32]),
    (15, &[128, 128, 64], &[64, 32]),
    (30, &[512, 256, 128], &[256, 128]),
];

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig {
            history_frames: 30,
            actor_hidden: vec![512, 256, 128],
            critic_hidden: vec![512, 256, 128],
            adaptation_hidden: vec![256, 128],
            init_std: 1.0,
            estimate_body_velocity: false,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub gamma: f64,
    pub lam: f64,
    pub steps_per_env: usize,
    pub epochs: usize,
    pub minibatches: usize,
    pub clip: f64,
    pub value_coef: f64,
    pub entropy_coef: f64,
    pub learning_rate: f64,
    /// "adaptive" (÷1.5 above 2·desired_kl, ×1.5 below desired_kl/2) or "fixed".
    pub schedule: String,
    pub desired_kl: f64,
    pub lr_bounds: [f64; 2],
    pub max_grad_norm: f64,
    /// Reward normalisation (running std of the discounted return). Off in the reference.
    pub normalize_rewards: bool,
    pub adaptation_lr: f64,
    /// Fraction of each minibatch the adaptation regression trains on (the rest is its test).
    pub adaptation_train_fraction: f64,
    /// Run the next rollout while the learner updates on the last one (the two use the two
    /// cores together). The next rollout then acts with the policy from before the update, one
    /// update old. Off by default, as the reference: docs/training.md measured +8 % env-steps/s
    /// but an adaptive learning rate that collapsed or ran away with it.
    pub overlap: bool,
    /// Left–right mirror augmentation: every update also trains on the rollout seen in a mirror
    /// (`wtw_core::symmetry`; `ppo::mirror_augmented` says why the old log-probabilities carry
    /// over). Doubles the learner's rows per minibatch. Not in the reference; docs/training.md
    /// measures it.
    pub mirror: bool,
    /// With `mirror`: the mirrored rows learn from a symmetry loss instead of the surrogate,
    /// coef · Σ_j (μ(M·o)_j − (M·μ(o))_j)² averaged over the mirrored rows, M·μ(o) from the same
    /// forward pass and held fixed: the mirrored state is taught the mirror of what the policy
    /// does where it has been, with no importance weight. As rsl_rl's symmetry loss
    /// (docs/training.md, "The symmetry loss"). 0 = off.
    pub symmetry_coef: f64,
    /// Keeps the action mean inside the range where an action has an effect:
    /// coef · Σ_j max(|μ_j| − clip, 0)², averaged over the rows, with clip the robot's action
    /// clip (±10). Beyond the clip the environment sees the clipped action whatever μ is, so
    /// nothing else pulls μ back and PPO's noise walks it away (leg 8: one hip's mean reached
    /// ±1100 and the symmetry loss on those rows took over the gradient; docs/training.md,
    /// "The action-mean bound"). Zero while μ stays inside the clip, so it changes nothing in a
    /// healthy run. Not in the reference; rl_games' `bounds_loss_coef` is the same idea.
    pub bound_coef: f64,
    /// Upper bound on the action σ (0 = none): after every optimiser step, and once when a run
    /// starts or resumes, each joint's σ is clipped to it. Not in the reference; the campaign's
    /// σ sat at 0.7 for 40 M env-steps (the entropy bonus against too little data), and its
    /// policies never learned to turn, where trot-small learned it as its σ fell through
    /// 0.6 → 0.5 (docs/training.md, "Turning and the action σ").
    pub max_std: f64,
    /// Per-command learning-rate gain, in command order (vx, vy, ωz, height, frequency, phase,
    /// offset, bound, duration, footswing, pitch, roll, stance width, stance length, aux): both
    /// optimisers step the first-layer weights that read command k, in every history frame and
    /// in all three networks, at gain[k] × the learning rate. Adam is blind to a gradient's
    /// scale, so this trains as an observation scaled by gain[k] would, while the observation
    /// and the exported weights stay the reference's (`ppo::command_lr_gains`). Why: footswing
    /// enters the frame × 0.15 (0.005–0.04 over its range) and the campaign's policies never
    /// followed it (apex 0.073 m for 0.04–0.20 m commands); docs/training.md, "Footswing's
    /// learning-rate gain". Not in the reference; all 1 = off.
    pub command_lr_gain: [f64; 15],
    /// Per-command centre, in command units and order: the three networks read command k as
    /// (command − centre[k]) × its scale, and the export folds the centre into the first-layer
    /// biases, so the deployed observation stays the reference's (`ppo::obs_shift`). Only for
    /// commands the mirror leaves alone (footswing, height, frequency, …). Not in the
    /// reference; all 0 = off.
    pub command_center: [f64; 15],
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            gamma: 0.99,
            lam: 0.95,
            steps_per_env: 24,
            epochs: 5,
            minibatches: 4,
            clip: 0.2,
            value_coef: 1.0,
            entropy_coef: 0.01,
            learning_rate: 1e-3,
            schedule: "adaptive".into(),
            desired_kl: 0.01,
            lr_bounds: [1e-5, 1e-2],
            max_grad_norm: 1.0,
            normalize_rewards: false,
            adaptation_lr: 1e-3,
            adaptation_train_fraction: 0.8,
            overlap: false,
            mirror: false,
            symmetry_coef: 0.0,
            bound_coef: 1.0,
            max_std: 0.0,
            command_lr_gain: [1.0; 15],
            command_center: [0.0; 15],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSettings {
    /// Stop after this many PPO iterations …
    pub max_iterations: u64,
    /// … or this much wall time [s], whichever comes first (0 = no limit).
    pub max_wall_s: f64,
    /// Checkpoint (resumable) and export every this many iterations.
    pub checkpoint_every: u64,
    /// Worker threads for the environments and the learner (0 = all cores).
    pub threads: usize,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            max_iterations: 100_000,
            max_wall_s: 0.0,
            checkpoint_every: 50,
            threads: 0,
        }
    }
}

impl TrainConfig {
    pub fn from_json(text: &str) -> Result<Self, String> {
        let value = serde_json::from_str(text).map_err(|e| format!("training config: {e}"))?;
        Self::from_value(value)
    }

    /// The one path from parsed JSON to a checked config, for [`TrainConfig::from_json`] and
    /// [`TrainConfig::load`] alike.
    fn from_value(value: serde_json::Value) -> Result<Self, String> {
        let mut cfg: TrainConfig =
            serde_json::from_value(value).map_err(|e| format!("training config: {e}"))?;
        cfg.validate()?;
        cfg.normalize();
        Ok(cfg)
    }

    /// Reads a config file. A file may name a parent, `"extends": "low-sigma.json"` (a path
    /// relative to its own folder), and hold only what it changes: its other keys are a JSON
    /// merge patch (RFC 7386) over the parent's: objects merge key by key, anything else
    /// (numbers, strings, arrays such as the teachers) replaces the parent's value whole, and a
    /// `null` drops the key back to its default. So a campaign leg's config states its variable
    /// and nothing else. A run's `config.json` and checkpoint record the resolved config, so a
    /// later edit of a parent does not change what a finished leg trained with (and `--resume`
    /// refuses a config whose resolution changed beyond `run`).
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        Self::from_value(Self::resolve(path, 0)?).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The file's JSON with its `extends` chain applied; `depth` stops a cycle.
    fn resolve(path: &std::path::Path, depth: usize) -> Result<serde_json::Value, String> {
        // A campaign's line grows a level per leg (K30's config is 8 deep), and a resume config
        // extends the leg's once more: the bound is there to stop a cycle, not to cap a line.
        const MAX_DEPTH: usize = 32;
        if depth > MAX_DEPTH {
            return Err(format!(
                "training config {}: more than {MAX_DEPTH} levels of \"extends\" (a cycle?)",
                path.display()
            ));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("reading {}: {e}", path.display()))?;
        let mut value: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| format!("training config {}: {e}", path.display()))?;
        let Some(parent) = value.as_object_mut().and_then(|o| o.remove("extends")) else {
            return Ok(value);
        };
        let parent = parent.as_str().ok_or_else(|| {
            format!(
                "training config {}: \"extends\" must be a file name",
                path.display()
            )
        })?;
        let parent_path = path
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join(parent);
        let mut base = Self::resolve(&parent_path, depth + 1)?;
        merge_patch(&mut base, &value);
        Ok(base)
    }

    /// One form for settings with two spellings: a `swing_lift` of [gain, base_m, lead_s] is
    /// [gain, base_m, lead_s, 0]. Applied to every loaded config and to a checkpoint's, so
    /// `--resume` does not refuse a checkpoint written in the other form.
    pub fn normalize(&mut self) {
        if let Some(lift) = self.kickstart.swing_lift.as_mut() {
            lift.resize(4, 0.0);
        }
    }

    /// Rejects settings that would crash or silently do nothing.
    pub fn validate(&self) -> Result<(), String> {
        let e = |m: &str| Err(format!("training config: {m}"));
        if self.env.num_envs == 0 || self.env.num_envs > 100_000 {
            return e("env.num_envs must be in 1..=100000");
        }
        if self.env.episode_steps < 2 {
            return e("env.episode_steps must be ≥ 2");
        }
        if !matches!(self.env.actuator.as_str(), "pd" | "net") {
            return e("env.actuator must be \"pd\" or \"net\"");
        }
        if !(0.0..=1.0).contains(&self.env.pd_fraction) {
            return e("env.pd_fraction must be in [0, 1]");
        }
        if !(0.0..=1.0).contains(&self.commands.stand_fraction) {
            return e("commands.stand_fraction must be in [0, 1]");
        }
        let sigma = self.rewards.standing_tracking_sigma;
        if !(sigma.is_finite() && sigma > 0.0) {
            return e("rewards.standing_tracking_sigma must be finite and > 0");
        }
        let n = &self.network;
        if !DEPLOYABLE_SHAPES.iter().any(|&(f, actor, adaptation)| {
            n.history_frames == f && n.actor_hidden == actor && n.adaptation_hidden == adaptation
        }) {
            return e(
                "network.history_frames, actor_hidden and adaptation_hidden must be a shape the \
                 core loads: 5 or 15 frames with [128, 128, 64] and [64, 32], or 30 frames with \
                 [512, 256, 128] and [256, 128]",
            );
        }
        if n.estimate_body_velocity && n.history_frames != 15 {
            return e(
                "network.estimate_body_velocity needs 15 history frames: the core's only shape \
                 with a velocity estimate is Small15Vel",
            );
        }
        let nets = [
            &self.network.actor_hidden,
            &self.network.critic_hidden,
            &self.network.adaptation_hidden,
        ];
        if nets
            .iter()
            .any(|h| h.is_empty() || h.iter().any(|&n| n == 0 || n > 8192))
        {
            return e("hidden layer sizes must be in 1..=8192, at least one layer");
        }
        let p = &self.ppo;
        if p.steps_per_env == 0 || p.epochs == 0 || p.minibatches == 0 {
            return e("ppo.steps_per_env, epochs and minibatches must be ≥ 1");
        }
        if self.env.num_envs * p.steps_per_env < p.minibatches * 2 {
            return e("each minibatch needs at least 2 transitions");
        }
        if !(p.symmetry_coef.is_finite() && p.symmetry_coef >= 0.0) {
            return e("ppo.symmetry_coef must be a finite number ≥ 0");
        }
        if !(self.kickstart.coef.is_finite() && self.kickstart.coef >= 0.0) {
            return e("kickstart.coef must be a finite number ≥ 0");
        }
        if let Some(lift) = &self.kickstart.swing_lift {
            let finite_non_negative = |v: &f64| v.is_finite() && *v >= 0.0;
            let valid = matches!(lift.len(), 3 | 4)
                && lift.iter().all(finite_non_negative)
                && lift[2] <= 0.1;
            if !valid {
                return e(
                    "kickstart.swing_lift: [gain, base_m, lead_s ≤ 0.1] or [gain, base_m, lead_s ≤ 0.1, lower_gain], each finite and ≥ 0",
                );
            }
            if self.kickstart.teachers.iter().all(|t| t.is_empty()) {
                return e("kickstart.swing_lift lifts the teachers' means: name a teacher");
            }
        }
        if let Some(gain) = self.kickstart.height_lift {
            if !(gain.is_finite() && (0.0..=2.0).contains(&gain)) {
                return e("kickstart.height_lift must be a finite gain in [0, 2]");
            }
            if self.kickstart.teachers.iter().all(|t| t.is_empty()) {
                return e("kickstart.height_lift lifts the teachers' means: name a teacher");
            }
        }
        if let Some(rate) = self.kickstart.height_rate {
            if !(rate.is_finite() && rate > 0.0) {
                return e("kickstart.height_rate must be a finite rate > 0 [m/s]");
            }
            if self.kickstart.height_lift.is_none() {
                return e(
                    "kickstart.height_rate limits the height lift: set kickstart.height_lift",
                );
            }
        }
        if self.kickstart.teacher_acts {
            if self.kickstart.teachers.iter().all(|t| t.is_empty()) {
                return e("kickstart.teacher_acts flies the teachers: name a teacher");
            }
            if p.learning_rate > 1e-5 || p.lr_bounds[1] > 1e-5 || p.adaptation_lr > 1e-5 {
                return e(
                    "kickstart.teacher_acts is a diagnostic (an off-policy rollout): pin ppo.learning_rate, ppo.lr_bounds and ppo.adaptation_lr at ≤ 1e-5",
                );
            }
        }
        if !(p.bound_coef.is_finite() && p.bound_coef >= 0.0) {
            return e("ppo.bound_coef must be a finite number ≥ 0");
        }
        if !p.command_lr_gain.iter().all(|g| g.is_finite() && *g > 0.0) {
            return e("ppo.command_lr_gain: each gain must be a finite number > 0");
        }
        if !p.command_center.iter().all(|c| c.is_finite()) {
            return e("ppo.command_center: each centre must be a finite number");
        }
        let mirrored = wtw_core::symmetry::mirror_changes_command;
        if let Some(k) = (0..15).find(|&k| p.command_center[k] != 0.0 && mirrored(k)) {
            return e(&format!(
                "ppo.command_center[{k}]: the mirror changes this command, so its centre must be 0"
            ));
        }
        if p.symmetry_coef > 0.0 && !p.mirror {
            return e("ppo.symmetry_coef needs ppo.mirror (it acts on the mirrored rows)");
        }
        if p.mirror && !wtw_core::symmetry::is_mirror_symmetric(&wtw_core::GO1_WTW) {
            return e("ppo.mirror needs a robot configuration that is its own mirror image");
        }
        if p.mirror && !self.env.trunk_com_at_origin {
            // The URDF's trunk COM sits 4.4 mm to the left: that body is not its mirror image.
            return e(
                "ppo.mirror needs env.trunk_com_at_origin (the URDF's trunk COM is off-centre)",
            );
        }
        if !matches!(p.schedule.as_str(), "adaptive" | "fixed") {
            return e("ppo.schedule must be \"adaptive\" or \"fixed\"");
        }
        if !(0.0..1.0).contains(&p.gamma) || !(0.0..=1.0).contains(&p.lam) {
            return e("ppo.gamma must be in [0, 1) and lam in [0, 1]");
        }
        if !(0.0 < p.adaptation_train_fraction && p.adaptation_train_fraction < 1.0) {
            return e("ppo.adaptation_train_fraction must be in (0, 1)");
        }
        if self.curriculum.bins == 0 || self.curriculum.bins > 201 {
            return e("curriculum.bins must be in 1..=201");
        }
        if self.commands.gait_weights.iter().any(|w| !(*w >= 0.0))
            || self.commands.gait_weights.iter().sum::<f64>() <= 0.0
        {
            return e("commands.gait_weights must be ≥ 0 with a positive sum");
        }
        if self.commands.resample_steps == 0 || self.domain_rand.motor_resample_steps == 0 {
            return e("resample intervals must be ≥ 1");
        }
        if self.run.checkpoint_every == 0 {
            return e("run.checkpoint_every must be ≥ 1");
        }
        let ranges = [
            self.commands.vy,
            self.commands.body_height,
            self.commands.frequency,
            self.commands.duration,
            self.commands.footswing_height,
            self.commands.pitch,
            self.commands.roll,
            self.commands.stance_width,
            self.commands.stance_length,
            self.commands.aux_reward,
            self.domain_rand.friction,
            self.domain_rand.restitution,
            self.domain_rand.added_mass,
            self.domain_rand.motor_strength,
            self.domain_rand.motor_offset,
            self.domain_rand.gravity_offset,
        ];
        if ranges
            .iter()
            .any(|[lo, hi]| !(lo.is_finite() && hi.is_finite() && lo <= hi))
        {
            return e("every [lo, hi] range must be finite with lo ≤ hi");
        }
        if self.domain_rand.friction[0] <= -1.0 {
            return e("domain_rand.friction must keep (μ + 1)/2 > 0");
        }
        Ok(())
    }
}

/// RFC 7386's JSON merge patch: `patch`'s objects merge into `target`'s key by key, a `null`
/// removes the key, and any other value replaces the target's whole.
fn merge_patch(target: &mut serde_json::Value, patch: &serde_json::Value) {
    let serde_json::Value::Object(patch) = patch else {
        *target = patch.clone();
        return;
    };
    if !target.is_object() {
        *target = serde_json::Value::Object(serde_json::Map::new());
    }
    if let serde_json::Value::Object(target) = target {
        for (key, value) in patch {
            if value.is_null() {
                target.remove(key);
            } else {
                merge_patch(
                    target.entry(key.clone()).or_insert(serde_json::Value::Null),
                    value,
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> TrainConfig {
        let path = format!("{}/configs/{name}", env!("CARGO_MANIFEST_DIR"));
        TrainConfig::load(std::path::Path::new(&path)).unwrap()
    }

    /// A folder of config files for one test, removed first so a rerun starts clean.
    fn config_dir(test: &str, files: &[(&str, &str)]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("wtw-config-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        for (name, text) in files {
            std::fs::write(dir.join(name), text).unwrap();
        }
        dir
    }

    /// A child names its parent and holds only its changes: objects merge key by key, arrays
    /// and numbers replace the parent's whole, `null` falls back to the default, and the chain
    /// resolves relative to each file's own folder.
    #[test]
    fn extends_applies_the_childs_keys_over_its_parents() {
        let dir = config_dir(
            "extends",
            &[
                (
                    "base.json",
                    r#"{"seed": 7, "env": {"num_envs": 64, "actuator": "pd"},
                        "kickstart": {"teachers": ["a", "b", "c", "d"], "coef": 0.5}}"#,
                ),
                (
                    "sub/child.json",
                    r#"{"extends": "../base.json", "env": {"num_envs": 32},
                        "kickstart": {"teachers": ["", "", "x", ""]}, "seed": null}"#,
                ),
                (
                    "sub/grandchild.json",
                    r#"{"extends": "child.json", "kickstart": {"coef": 0.25}}"#,
                ),
            ],
        );
        let base = TrainConfig::load(&dir.join("base.json")).unwrap();
        let child = TrainConfig::load(&dir.join("sub/child.json")).unwrap();
        let grandchild = TrainConfig::load(&dir.join("sub/grandchild.json")).unwrap();
        assert_eq!((base.seed, base.env.num_envs), (7, 64));
        assert_eq!(child.env.num_envs, 32, "the child's value");
        assert_eq!(
            child.env.actuator, "pd",
            "a sibling key the child left alone"
        );
        assert_eq!(child.seed, TrainConfig::default().seed, "null: the default");
        assert_eq!(
            child.kickstart.teachers,
            ["", "", "x", ""].map(String::from)
        );
        assert_eq!(child.kickstart.coef, 0.5);
        let mut expected = child.clone();
        expected.kickstart.coef = 0.25;
        assert_eq!(grandchild, expected);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A cycle, a missing parent, a non-string `extends` and an unknown key in a child are each
    /// refused with the file named.
    #[test]
    fn a_bad_extends_chain_is_refused() {
        let dir = config_dir(
            "extends-bad",
            &[
                ("a.json", r#"{"extends": "b.json"}"#),
                ("b.json", r#"{"extends": "a.json"}"#),
                ("orphan.json", r#"{"extends": "missing.json"}"#),
                ("number.json", r#"{"extends": 3}"#),
                (
                    "typo.json",
                    r#"{"extends": "ok.json", "env": {"num_env": 3}}"#,
                ),
                ("ok.json", r#"{"seed": 2}"#),
            ],
        );
        let err = |name: &str| TrainConfig::load(&dir.join(name)).unwrap_err();
        assert!(err("a.json").contains("a cycle"), "{}", err("a.json"));
        assert!(err("orphan.json").contains("missing.json"));
        assert!(err("number.json").contains("must be a file name"));
        assert!(err("typo.json").contains("num_env"), "{}", err("typo.json"));
        assert_eq!(TrainConfig::load(&dir.join("ok.json")).unwrap().seed, 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The newest leg's config extended once more (what a resume raising `run.max_wall_s`
    /// writes, docs/training.md) loads: its line is deep, and the cycle guard must not cut it.
    #[test]
    fn the_newest_legs_config_can_be_extended_by_a_resume_config() {
        let shipped =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/velocity-estimate.json");
        let text = format!(
            r#"{{"extends": {:?}, "run": {{"max_wall_s": 7200.0}}}}"#,
            shipped.to_str().unwrap()
        );
        let dir = config_dir("extends-resume", &[("resume.json", &text)]);
        let c = TrainConfig::load(&dir.join("resume.json")).unwrap();
        assert_eq!(c.run.max_wall_s, 7200.0);
        assert!(c.network.estimate_body_velocity);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Legs K14 and K15 (docs/training.md, "Footswing's learning-rate gain") are leg K12's
    /// config with body height trained over [−0.15, 0.10] m, and differ from each other only in
    /// footswing's learning-rate gain: the experiment's one variable. K16 raises the gains; K17
    /// is K12's with 1 024 envs, K18 K12's with footswing's penalty ×3, K19 K13's with σ ≤ 0.25,
    /// K20 K19's with the frequency from 1.5 Hz, K21 K20's without the bound's teacher, K22
    /// K20's with the teacher fading out, K23 K21's with the default teaching pronk and bound, K24
    /// K23's with a quarter of the envs on PD, K25 K23's with the commands resampled every 5 s; …
    /// K30 K28's with the velocity estimate, K31 K30's with a later wall limit, K32 K30's with the
    /// teachers fading out, K33 K31's with footswing read centred and at K14's gain (two
    /// changes, one question: can the policy condition on footswing), and its control
    /// `footswing-fixed.json` K31's with footswing always 0.22 m.
    #[test]
    fn each_legs_config_differs_from_its_parent_only_in_its_variable() {
        let k12_path = format!(
            "{}/../policies/go1-gaits-k12/config.json",
            env!("CARGO_MANIFEST_DIR")
        );
        let k12 = TrainConfig::load(std::path::Path::new(&k12_path)).unwrap();
        let gain = shipped("footswing-gain.json");
        let mut control = shipped("height-stage.json");
        assert_eq!(control.ppo.command_lr_gain, [1.0; 15]);
        assert_eq!(control.commands.body_height, [-0.15, 0.10]);
        let mut expected_gain = [1.0; 15];
        expected_gain[9] = 6.667;
        assert_eq!(gain.ppo.command_lr_gain, expected_gain);
        control.ppo.command_lr_gain = expected_gain;
        assert_eq!(control, gain);
        // Each config, its own changes undone, is K12's but for the wall limit.
        let is_k12_elsewhere = |mut c: TrainConfig, name: &str| {
            c.run.max_wall_s = k12.run.max_wall_s;
            assert_eq!(c, k12, "{name} differs from K12's config elsewhere");
        };
        control.ppo.command_lr_gain = [1.0; 15];
        control.commands.body_height = k12.commands.body_height;
        is_k12_elsewhere(control, "height-stage.json");
        // Leg K16: K14's with larger gains (footswing 25, height 5) and its own wall limit.
        let mut k16 = shipped("footswing-gain-25.json");
        let mut gains = [1.0; 15];
        (gains[3], gains[9]) = (5.0, 25.0);
        assert_eq!(k16.ppo.command_lr_gain, gains);
        k16.ppo.command_lr_gain = gain.ppo.command_lr_gain;
        k16.run.max_wall_s = gain.run.max_wall_s;
        assert_eq!(
            k16, gain,
            "footswing-gain-25.json differs from K14's elsewhere"
        );
        // Leg K17: K12's with four times the envs per update (the export-swing question).
        let mut k17 = shipped("bigger-batch.json");
        assert_eq!((k17.env.num_envs, k12.env.num_envs), (1024, 256));
        k17.env.num_envs = k12.env.num_envs;
        is_k12_elsewhere(k17, "bigger-batch.json");
        // Leg K18: K12's with the footswing penalty three times the reference's.
        let mut k18 = shipped("footswing-weight.json");
        assert_eq!(k18.rewards.feet_clearance_cmd_linear, -90.0);
        k18.rewards.feet_clearance_cmd_linear = k12.rewards.feet_clearance_cmd_linear;
        is_k12_elsewhere(k18, "footswing-weight.json");
        // Leg K19: K13's (K12's with the usual learning-rate cap, 2e-3) with σ capped at 0.25
        // in place of 0.5: the exploration noise as the cause of the export swing.
        let mut k19 = shipped("low-sigma.json");
        assert_eq!((k19.ppo.max_std, k12.ppo.max_std), (0.25, 0.5));
        assert_eq!(k19.ppo.lr_bounds, [1e-5, 2e-3]);
        k19.ppo.max_std = k12.ppo.max_std;
        k19.ppo.lr_bounds = k12.ppo.lr_bounds;
        // Two threads: it ran alone (K12 and K13 shared the cores).
        assert_eq!((k19.run.threads, k12.run.threads), (2, 1));
        k19.run.threads = k12.run.threads;
        is_k12_elsewhere(k19, "low-sigma.json");
        // Leg K20: K19's with the gait frequency sampled from 1.5 Hz in place of 2 (K19's
        // exports walk at 2 Hz worst), and its own wall limit.
        let k19 = shipped("low-sigma.json");
        let mut k20 = shipped("low-freq.json");
        assert_eq!(
            (k20.commands.frequency, k19.commands.frequency),
            ([1.5, 4.0], [2.0, 4.0])
        );
        k20.commands.frequency = k19.commands.frequency;
        k20.run.max_wall_s = k19.run.max_wall_s;
        assert_eq!(k20, k19, "low-freq.json differs from K19's elsewhere");
        // Leg K21: K20's without the bound's teacher (it bounds in place: 0.06 m/s at a 1 m/s
        // command), and its own wall limit.
        let k20 = shipped("low-freq.json");
        let mut k21 = shipped("no-teacher.json");
        assert_eq!(k21.kickstart.teachers, [""; 4].map(String::from));
        assert_eq!(k21.kickstart.coef_at(0), 0.0);
        assert_eq!(k20.kickstart.teachers[2], "policies/go1-teachers/bound");
        k21.kickstart.teachers = k20.kickstart.teachers.clone();
        k21.run.max_wall_s = k20.run.max_wall_s;
        assert_eq!(k21, k20, "no-teacher.json differs from K20's elsewhere");
        // Leg K22: K20's with the bound's teacher fading out over 500 iterations (K10's way to
        // its default), and its own wall limit.
        let mut k22 = shipped("fade-teacher.json");
        assert_eq!(
            (
                k22.kickstart.decay_iterations,
                k20.kickstart.decay_iterations
            ),
            (500, 0)
        );
        assert_eq!(k22.kickstart.coef_at(250), k20.kickstart.coef / 2.0);
        assert_eq!(k22.kickstart.coef_at(500), 0.0);
        k22.kickstart.decay_iterations = 0;
        k22.run.max_wall_s = k20.run.max_wall_s;
        assert_eq!(k22, k20, "fade-teacher.json differs from K20's elsewhere");
        // Leg K23: K21's with the default (K10's export, whose bound walks forward at 2 Hz) as
        // the teacher of the two gaits that slid off their clocks in K21, pronk and bound, at
        // K20's constant weight; and its own wall limit.
        let k21 = shipped("no-teacher.json");
        let mut k23 = shipped("k10-teacher.json");
        let k10 = "policies/go1-gaits-k10/policy.wtwb";
        assert_eq!(k23.kickstart.teachers, [k10, "", k10, ""].map(String::from));
        assert_eq!(
            (k23.kickstart.coef, k23.kickstart.decay_iterations),
            (k20.kickstart.coef, 0)
        );
        k23.kickstart.teachers = k21.kickstart.teachers.clone();
        k23.run.max_wall_s = k21.run.max_wall_s;
        assert_eq!(k23, k21, "k10-teacher.json differs from K21's elsewhere");
        // Leg K24: K23's with a quarter of the envs on the drivers' PD law (K23's exports fell
        // in the gait-switching scenarios under PD only), one thread (it ran beside K23's
        // continuation) and its own wall limit.
        let k23 = shipped("k10-teacher.json");
        let mut k24 = shipped("pd-mix.json");
        assert_eq!((k24.env.pd_fraction, k23.env.pd_fraction), (0.25, 0.0));
        assert_eq!(k24.env.actuator, "net");
        k24.env.pd_fraction = 0.0;
        k24.run = k23.run.clone();
        assert_eq!(k24, k23, "pd-mix.json differs from K23's elsewhere");
        // Leg K25: K23's with the commands resampled every 5 s in place of 10 (three gait
        // switches per episode in place of one: the switches are where its exports fall), one
        // thread (beside K24) and its own wall limit.
        let mut k25 = shipped("more-switches.json");
        assert_eq!(
            (k25.commands.resample_steps, k23.commands.resample_steps),
            (250, 500)
        );
        k25.commands.resample_steps = k23.commands.resample_steps;
        k25.run = k23.run.clone();
        assert_eq!(k25, k23, "more-switches.json differs from K23's elsewhere");
        // Leg K26: K25's with 15 % of the commands standing (vx = vy = ωz = 0: K25's exports
        // creep forward at a zero command) and its own wall limit, on two threads.
        let k25 = shipped("more-switches.json");
        let mut k26 = shipped("stand-still.json");
        assert_eq!(
            (k26.commands.stand_fraction, k25.commands.stand_fraction),
            (0.15, 0.0)
        );
        k26.commands.stand_fraction = 0.0;
        k26.run = k25.run.clone();
        assert_eq!(k26, k25, "stand-still.json differs from K25's elsewhere");
        // Leg K27: K26's with a sharper velocity-tracking σ in standing intervals (0.03 in place
        // of 0.25: K26's exports still creep and turn at a zero command).
        let k26 = shipped("stand-still.json");
        let mut k27 = shipped("standing-sigma.json");
        assert_eq!(
            (
                k27.rewards.standing_tracking_sigma,
                k26.rewards.standing_tracking_sigma
            ),
            (0.03, 0.25)
        );
        k27.rewards.standing_tracking_sigma = k26.rewards.standing_tracking_sigma;
        assert_eq!(k27, k26, "standing-sigma.json differs from K26's elsewhere");
        // Leg K28: K27's with the symmetry loss 10× stronger (coefficient 1.0 in place of 0.1:
        // K27's exports turn at a zero command unless symmetrized) and its own wall limit.
        let k27 = shipped("standing-sigma.json");
        let mut k28 = shipped("strong-symmetry.json");
        assert_eq!((k28.ppo.symmetry_coef, k27.ppo.symmetry_coef), (1.0, 0.1));
        k28.ppo.symmetry_coef = k27.ppo.symmetry_coef;
        k28.run = k27.run.clone();
        assert_eq!(
            k28, k27,
            "strong-symmetry.json differs from K27's elsewhere"
        );
        // Leg K29: K28's config, started from K28's export 750 (a start point, not a setting),
        // with its own wall limit.
        let k28 = shipped("strong-symmetry.json");
        let mut k29 = shipped("from-750.json");
        assert_ne!(k29.run.max_wall_s, k28.run.max_wall_s);
        k29.run = k28.run.clone();
        assert_eq!(k29, k28, "from-750.json differs from K28's elsewhere");
        // Leg K30: K28's with the adaptation module estimating the body velocity too.
        let mut k30 = shipped("velocity-estimate.json");
        assert!(k30.network.estimate_body_velocity && !k28.network.estimate_body_velocity);
        assert_eq!(k30.network.privileged_len(), 5);
        k30.network.estimate_body_velocity = false;
        k30.run = k28.run.clone();
        assert_eq!(
            k30, k28,
            "velocity-estimate.json differs from K28's elsewhere"
        );
        // Leg K31: K30 resumed; only the wall limit rises past K30's 3602 s (what `--resume`
        // accepts).
        let k30 = shipped("velocity-estimate.json");
        let mut k31 = shipped("velocity-estimate-k31.json");
        assert!(k31.run.max_wall_s > 3602.0);
        k31.run.max_wall_s = k30.run.max_wall_s;
        assert_eq!(
            k31, k30,
            "velocity-estimate-k31.json differs from K30's elsewhere"
        );
        // Leg K32: K30's with the K10 teachers fading to 0 over 500 iterations (as K10's own
        // bound teacher did), and its own wall limit.
        let mut k32 = shipped("fade-k10-teacher.json");
        assert_eq!(
            (
                k32.kickstart.decay_iterations,
                k30.kickstart.decay_iterations
            ),
            (500, 0)
        );
        k32.kickstart.decay_iterations = 0;
        k32.run = k30.run.clone();
        assert_eq!(
            k32, k30,
            "fade-k10-teacher.json differs from K30's elsewhere"
        );
        // Leg K33: K31's with footswing read centred at 0.14 m (its trained range's middle) and
        // stepped at K14's learning-rate gain, and its own wall limit.
        let mut k33 = shipped("footswing-centre.json");
        let mut centre = [0.0; 15];
        centre[9] = 0.14;
        assert_eq!(k33.ppo.command_center, centre);
        let mut gain = [1.0; 15];
        gain[9] = 6.667;
        assert_eq!(k33.ppo.command_lr_gain, gain);
        k33.ppo.command_center = [0.0; 15];
        k33.ppo.command_lr_gain = [1.0; 15];
        let k31 = shipped("velocity-estimate-k31.json");
        k33.run = k31.run.clone();
        assert_eq!(
            k33, k31,
            "footswing-centre.json differs from K31's elsewhere"
        );
        // K33's control: K31's with footswing always 0.22 m, and its own wall limit.
        let mut fixed = shipped("footswing-fixed.json");
        assert_eq!(fixed.commands.footswing_height, [0.22, 0.22]);
        fixed.commands.footswing_height = k31.commands.footswing_height;
        fixed.run = k31.run.clone();
        assert_eq!(
            fixed, k31,
            "footswing-fixed.json differs from K31's elsewhere"
        );
        // Leg K34: the control's fixed 0.22 m footswing on trot alone, trained from scratch
        // (a start point, not a setting) without K31's teachers, and its own wall limit: does
        // a policy that has not settled into the line's low swing learn a high one?
        let mut k34 = shipped("high-swing-scratch.json");
        assert_eq!(k34.commands.gait_weights, [0.0, 1.0, 0.0, 0.0]);
        assert_eq!(k34.kickstart.teachers, [""; 4].map(String::from));
        assert_eq!(k34.kickstart.coef_at(0), 0.0);
        k34.commands.gait_weights = k31.commands.gait_weights;
        k34.kickstart = k31.kickstart.clone();
        k34.run = k31.run.clone();
        let mut control = shipped("footswing-fixed.json");
        control.run = k31.run.clone();
        assert_eq!(
            k34, control,
            "high-swing-scratch.json differs from the control's elsewhere"
        );
        // Leg K35: K31's with K31's own checkpoint as every gait's teacher at 0.3, its swinging
        // feet lifted towards the footswing command, and its own wall limit.
        let mut k35 = shipped("lifted-teacher.json");
        let k31_dir = "policies/go1-gaits-k31".to_string();
        assert_eq!(
            k35.kickstart.teachers,
            std::array::from_fn(|_| k31_dir.clone())
        );
        assert_eq!(
            (k35.kickstart.coef, k35.kickstart.swing_lift),
            (0.3, Some(vec![1.0, 0.085, 0.03, 0.0]))
        );
        k35.kickstart = k31.kickstart.clone();
        k35.run = k31.run.clone();
        assert_eq!(k35, k31, "lifted-teacher.json differs from K31's elsewhere");
        // Leg K36: K35's with footswing read centred and stepped at K33's gain (its student
        // does not learn the teacher's command-dependent lift), and its own wall limit.
        let k35 = shipped("lifted-teacher.json");
        let mut k36 = shipped("lifted-teacher-centred.json");
        let k33 = shipped("footswing-centre.json");
        assert_eq!(
            (k36.ppo.command_center, k36.ppo.command_lr_gain),
            (k33.ppo.command_center, k33.ppo.command_lr_gain)
        );
        k36.ppo = k35.ppo.clone();
        k36.run = k35.run.clone();
        assert_eq!(
            k36, k35,
            "lifted-teacher-centred.json differs from K35's elsewhere"
        );
        // Leg K37: K36's with a stronger lift (gain 1.5) and a drop for commands under the base
        // (lower_gain 1: the apex must fall under 5 cm at a 0.04 m command for a slope of 0.7),
        // and its own wall limit.
        let k36 = shipped("lifted-teacher-centred.json");
        let mut k37 = shipped("lifted-teacher-lower.json");
        assert_eq!(k37.kickstart.swing_lift, Some(vec![1.5, 0.085, 0.03, 1.0]));
        k37.kickstart.swing_lift = k36.kickstart.swing_lift.clone();
        k37.run = k36.run.clone();
        assert_eq!(
            k37, k36,
            "lifted-teacher-lower.json differs from K36's elsewhere"
        );
        // Leg K40: K38's with body height commanded over the goal's range, the teachers' feet
        // lowered by it (reading it as 0), height read centred at a gain of 2, and its own wall
        // limit.
        let k38 = shipped("lifted-teacher-lower.json");
        let mut k40 = shipped("height-lift.json");
        assert_eq!(k40.commands.body_height, [-0.15, 0.10]);
        assert_eq!(k40.kickstart.height_lift, Some(1.0));
        let (mut centre, mut gain) = (k38.ppo.command_center, k38.ppo.command_lr_gain);
        (centre[3], gain[3]) = (-0.025, 2.0);
        assert_eq!(
            (k40.ppo.command_center, k40.ppo.command_lr_gain),
            (centre, gain)
        );
        k40.commands.body_height = k38.commands.body_height;
        k40.kickstart.height_lift = None;
        k40.ppo = k38.ppo.clone();
        k40.run = k38.run.clone();
        assert_eq!(k40, k38, "height-lift.json differs from K38's elsewhere");
        // Leg K41: K40's with the height range cut to the reachable −0.15…0.05 (centred at
        // −0.05).
        let k40 = shipped("height-lift.json");
        let mut k41 = shipped("height-lift-short.json");
        assert_eq!(k41.commands.body_height, [-0.15, 0.05]);
        assert_eq!(k41.ppo.command_center[3], -0.05);
        k41.commands.body_height = k40.commands.body_height;
        k41.ppo.command_center[3] = k40.ppo.command_center[3];
        assert_eq!(
            k41, k40,
            "height-lift-short.json differs from K40's elsewhere"
        );
        // Leg K42: K38's with the lift that tracked the footswing target best when the teacher
        // was flown (gain 1, lead 0.06 s, lower_gain 0.5), and its own wall limit.
        let mut k42 = shipped("matched-lift.json");
        assert_eq!(k42.kickstart.swing_lift, Some(vec![1.0, 0.085, 0.06, 0.5]));
        k42.kickstart.swing_lift = k38.kickstart.swing_lift.clone();
        k42.run = k38.run.clone();
        assert_eq!(k42, k38, "matched-lift.json differs from K38's elsewhere");
    }

    /// The staged line and the one-gait teachers (docs/training.md) are a campaign
    /// configuration with only the gait mix and the wall limit changed: stage A trot only, stage
    /// B all four gaits with trot kept at twice the others' share, each teacher its one gait
    /// (the mirrored trot teacher on the mirrored campaign configuration).
    #[test]
    fn the_staged_configs_are_the_campaign_config_with_another_gait_mix() {
        for (name, base, weights) in [
            ("staged-trot.json", "gaits.json", [0.0, 1.0, 0.0, 0.0]),
            ("staged-gaits.json", "gaits.json", [0.2, 0.4, 0.2, 0.2]),
            (
                "teacher-bound-from-trot.json",
                "gaits.json",
                [0.0, 0.0, 1.0, 0.0],
            ),
            ("teacher-bound.json", "gaits.json", [0.0, 0.0, 1.0, 0.0]),
            ("teacher-pace.json", "gaits.json", [0.0, 0.0, 0.0, 1.0]),
            (
                "teacher-trot-mirror.json",
                "gaits-mirror.json",
                [0.0, 1.0, 0.0, 0.0],
            ),
        ] {
            let gaits = shipped(base);
            let mut staged = shipped(name);
            assert_eq!(staged.commands.gait_weights, weights, "{name}");
            staged.commands.gait_weights = gaits.commands.gait_weights;
            staged.run.max_wall_s = gaits.run.max_wall_s;
            assert_eq!(staged, gaits, "{name} differs from {base} elsewhere");
        }
    }

    /// Leg K2's config is leg K1's with a teacher for every gait (the trot teacher swapped for
    /// the mirrored one, bound and pace added) and its own wall limit: the legs differ in the
    /// teachers only.
    #[test]
    fn the_four_teacher_config_is_k1s_with_a_teacher_per_gait() {
        let k1 = shipped("kickstart-gaits.json");
        let mut k2 = shipped("kickstart-gaits-4.json");
        assert!(k2.kickstart.teachers.iter().all(|t| !t.is_empty()));
        assert_eq!(
            k2.kickstart.teachers[0], k1.kickstart.teachers[0],
            "the same pronk teacher"
        );
        k2.kickstart.teachers = k1.kickstart.teachers.clone();
        k2.run.max_wall_s = k1.run.max_wall_s;
        assert_eq!(k2, k1);
    }

    #[test]
    fn the_full_config_is_the_reference_and_small_differs_where_documented() {
        let full = shipped("full.json");
        let mut reference = TrainConfig::default();
        reference.run.checkpoint_every = 400;
        assert_eq!(full, reference);
        let small = shipped("small.json");
        assert_eq!(small.network.history_frames, 5);
        assert_eq!(small.commands.gait_weights, [0.0, 1.0, 0.0, 0.0]);
        // Rewards, curriculum and domain randomisation stay the reference's.
        assert_eq!(small.rewards, reference.rewards);
        assert_eq!(small.curriculum, reference.curriculum);
        assert_eq!(small.domain_rand, reference.domain_rand);
    }

    #[test]
    fn mirror_is_refused_on_a_body_that_is_not_its_mirror_image() {
        let mut c = shipped("gaits-mirror.json");
        assert!(c.ppo.mirror, "gaits-mirror.json trains with the mirror");
        assert!(c.validate().is_ok());
        c.env.trunk_com_at_origin = false;
        let err = c.validate().unwrap_err();
        assert!(err.contains("trunk_com_at_origin"), "{err}");
        c.env.trunk_com_at_origin = true;
        c.ppo.mirror = false;
        assert!(c.ppo.symmetry_coef > 0.0);
        let err = c.validate().unwrap_err();
        assert!(err.contains("symmetry_coef"), "{err}");
        c.ppo.symmetry_coef = 0.0;
        c.env.trunk_com_at_origin = false;
        assert!(c.validate().is_ok());
    }

    /// Each shape the trainer may export loads in the core's `AnyShape`, as the frames it says.
    #[test]
    fn every_deployable_shape_loads_in_the_core() {
        let velocity = [(15, true)];
        let shapes = DEPLOYABLE_SHAPES.iter().map(|s| (*s, false)).chain(
            DEPLOYABLE_SHAPES
                .iter()
                .filter(|s| velocity.contains(&(s.0, true)))
                .map(|s| (*s, true)),
        );
        for ((frames, actor, adaptation), estimate_body_velocity) in shapes {
            let network = NetworkConfig {
                history_frames: frames,
                actor_hidden: actor.to_vec(),
                critic_hidden: vec![16],
                adaptation_hidden: adaptation.to_vec(),
                init_std: 1.0,
                estimate_body_velocity,
            };
            let model = crate::train::ppo::ActorCritic::new(frames * 70, &network, 1).unwrap();
            let export = model.export_policy().unwrap();
            let policy =
                wtw_core::policy::AnyShape::load_modules(&export.source(), &export.source())
                    .unwrap_or_else(|e| panic!("{frames} frames: {e}"));
            assert_eq!(policy.frames(), frames);
            assert_eq!(policy.estimates_velocity(), estimate_body_velocity);
        }
        // The velocity estimate exists in the core for 15 frames only.
        let text = r#"{"network": {"history_frames": 5, "actor_hidden": [128, 128, 64],
                       "critic_hidden": [16], "adaptation_hidden": [64, 32],
                       "estimate_body_velocity": true}}"#;
        assert!(TrainConfig::from_json(text)
            .unwrap_err()
            .contains("needs 15 history frames"));
        // One hidden size off is refused before any training.
        let text = r#"{"network": {"history_frames": 15, "actor_hidden": [128, 128, 32],
                       "critic_hidden": [16], "adaptation_hidden": [64, 32]}}"#;
        assert!(TrainConfig::from_json(text)
            .unwrap_err()
            .contains("shape the core loads"));
    }

    #[test]
    fn the_kickstart_weight_decays_linearly_and_is_zero_without_teachers() {
        let mut k = KickstartConfig {
            coef: 2.0,
            decay_iterations: 100,
            ..KickstartConfig::default()
        };
        assert_eq!(k.coef_at(0), 0.0, "no teachers, no loss");
        k.teachers[1] = "out/trot".into();
        assert_eq!(k.coef_at(0), 2.0);
        assert_eq!(k.coef_at(25), 1.5);
        assert_eq!(k.coef_at(100), 0.0);
        assert_eq!(k.coef_at(1000), 0.0);
        k.decay_iterations = 0;
        assert_eq!(k.coef_at(1000), 2.0);
    }

    /// A swing lift without its lower gain loads as the same lift with 0, so the two forms
    /// compare equal (as `--resume` compares a config with its checkpoint's).
    #[test]
    fn a_swing_lift_without_a_lower_gain_loads_as_one_with_zero() {
        let load = TrainConfig::from_json;
        let short = load(
            r#"{"kickstart": {"teachers": ["a", "", "", ""], "swing_lift": [1.0, 0.08, 0.03]}}"#,
        );
        let long = load(
            r#"{"kickstart": {"teachers": ["a", "", "", ""], "swing_lift": [1.0, 0.08, 0.03, 0.0]}}"#,
        );
        let other = load(
            r#"{"kickstart": {"teachers": ["a", "", "", ""], "swing_lift": [1.0, 0.08, 0.03, 0.5]}}"#,
        );
        let short = short.unwrap();
        assert_eq!(short.kickstart.swing_lift, Some(vec![1.0, 0.08, 0.03, 0.0]));
        assert_eq!(short, long.unwrap());
        assert_ne!(short, other.unwrap());
    }

    #[test]
    fn bad_configs_are_refused_with_the_key_named() {
        for (text, key) in [
            (r#"{"env": {"num_envs": 0}}"#, "num_envs"),
            (r#"{"env": {"actuator": "hydraulic"}}"#, "actuator"),
            (r#"{"env": {"pd_fraction": 1.5}}"#, "pd_fraction"),
            (r#"{"env": {"pd_fraction": -0.1}}"#, "pd_fraction"),
            (
                r#"{"commands": {"stand_fraction": 1.01}}"#,
                "stand_fraction",
            ),
            (
                r#"{"commands": {"stand_fraction": -0.5}}"#,
                "stand_fraction",
            ),
            (
                r#"{"rewards": {"standing_tracking_sigma": 0}}"#,
                "standing_tracking_sigma",
            ),
            (
                r#"{"rewards": {"standing_tracking_sigma": -0.1}}"#,
                "standing_tracking_sigma",
            ),
            (r#"{"network": {"actor_hidden": []}}"#, "hidden"),
            (r#"{"ppo": {"schedule": "cosine"}}"#, "schedule"),
            (r#"{"commands": {"frequency": [4.0, 2.0]}}"#, "range"),
            (
                r#"{"commands": {"gait_weights": [0, 0, 0, 0]}}"#,
                "gait_weights",
            ),
            (r#"{"ppo": {"gamma": 1.5}}"#, "gamma"),
            (r#"{"kickstart": {"coef": -1}}"#, "kickstart.coef"),
            (
                r#"{"kickstart": {"swing_lift": [1.0, 0.08, 0.5]}}"#,
                "kickstart.swing_lift",
            ),
            (
                r#"{"kickstart": {"swing_lift": [-1.0, 0.08, 0.03]}}"#,
                "kickstart.swing_lift",
            ),
            (
                r#"{"kickstart": {"swing_lift": [1.0, 0.08]}}"#,
                "kickstart.swing_lift",
            ),
            (
                r#"{"kickstart": {"teachers": ["", "", "", ""], "swing_lift": [1.0, 0.08, 0.03]}}"#,
                "name a teacher",
            ),
            (
                r#"{"kickstart": {"swing_lift": [1.0, 0.08, 0.03, -1.0]}}"#,
                "kickstart.swing_lift",
            ),
            (
                r#"{"kickstart": {"teachers": ["a", "", "", ""], "height_lift": -1.0}}"#,
                "kickstart.height_lift",
            ),
            (
                r#"{"kickstart": {"teachers": ["a", "", "", ""], "height_lift": 3.0}}"#,
                "kickstart.height_lift",
            ),
            (
                r#"{"kickstart": {"teachers": ["a", "", "", ""], "height_lift": 1.0, "height_rate": 0}}"#,
                "kickstart.height_rate must be",
            ),
            (
                r#"{"kickstart": {"teachers": ["a", "", "", ""], "height_rate": 0.3}}"#,
                "set kickstart.height_lift",
            ),
            (
                r#"{"kickstart": {"teachers": ["a", "", "", ""], "teacher_acts": true}}"#,
                "kickstart.teacher_acts is a diagnostic",
            ),
            (
                r#"{"kickstart": {"teachers": ["a", "", "", ""], "teacher_acts": true}, "ppo": {"lr_bounds": [1e-5, 1e-5], "adaptation_lr": 1e-5}}"#,
                "kickstart.teacher_acts is a diagnostic",
            ),
            (
                r#"{"kickstart": {"teachers": ["", "", "", ""], "teacher_acts": true}}"#,
                "kickstart.teacher_acts flies",
            ),
            (
                r#"{"kickstart": {"teachers": ["", "", "", ""], "height_lift": 1.0}}"#,
                "kickstart.height_lift lifts",
            ),
            (
                r#"{"ppo": {"command_center": [0,0.1,0,0,0,0,0,0,0,0,0,0,0,0,0]}}"#,
                "command_center[1]",
            ),
            (
                r#"{"ppo": {"command_center": [0,0,0,0,0,0.5,0,0,0,0,0,0,0,0,0]}}"#,
                "command_center[5]",
            ),
            (r#"{"typo": 1}"#, "unknown field"),
        ] {
            let e = TrainConfig::from_json(text).unwrap_err();
            assert!(e.contains(key), "{text}: {e}");
        }
    }
}
