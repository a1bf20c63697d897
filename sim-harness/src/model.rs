//! The simulated Go1: its Isaac-Gym-like MJCF (embedded, so the binary runs anywhere) and the
//! terrain a scenario puts under it.

use serde::{Deserialize, Serialize};

/// `tests/data/robots/go1/go1_isaac.xml`, derived from Menagerie + the WTW URDF by
/// `derive_go1_isaac.py` (every change is listed there).
pub const GO1_ISAAC_MJCF: &str = include_str!("../../tests/data/robots/go1/go1_isaac.xml");

/// Where the terrain goes in the robot file.
const TERRAIN_MARKER: &str = "<!-- TERRAIN -->";

/// Looks only, for rendered videos and the viewer: a brighter headlight, a checker floor (motion
/// is visible against it), and the collision geoms the model has instead of meshes coloured and
/// in a group drawn by default. None of it enters the physics (MuJoCo's dynamics never read
/// lights, materials, rgba or geom groups).
const VISUALS: &str = r#"<visual><headlight ambient="0.35 0.35 0.35" diffuse="0.65 0.65 0.65" specular="0.1 0.1 0.1"/><global offwidth="640" offheight="480"/></visual>
  <asset><texture name="floor_grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.40" rgb2="0.22 0.25 0.28" width="256" height="256"/>
    <material name="floor_grid" texture="floor_grid" texrepeat="4 4" texuniform="true"/></asset>
  <worldbody>"#;

/// Physics step of the model [s] (Isaac Gym's `sim.dt`).
pub const PHYSICS_DT: f64 = 0.005;
/// Physics steps per policy step (Isaac Gym's `control.decimation`): 50 Hz control.
pub const DECIMATION: usize = 4;
/// Initial trunk height [m] (WTW `init_state.pos`).
pub const INITIAL_HEIGHT: f64 = 0.34;

/// Ground under the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Terrain {
    /// Sliding friction of the floor (and platforms). Terrain geoms have a higher contact
    /// priority than the feet, so this value is the contact's friction (without priority
    /// MuJoCo would take the max with the feet's 1 and a slippery floor would not be).
    #[serde(default = "one")]
    pub friction: f64,
    /// Random platforms (the paper's out-of-distribution terrain), if any.
    #[serde(default)]
    pub platforms: Option<Platforms>,
}

fn one() -> f64 {
    1.0
}

impl Default for Terrain {
    fn default() -> Self {
        Terrain {
            friction: 1.0,
            platforms: None,
        }
    }
}

/// A grid of square boxes with random heights in [0, max_height], starting ahead of the robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Platforms {
    /// Tallest platform [m] (paper: 0.16).
    pub max_height: f64,
    /// Side of one platform [m].
    #[serde(default = "default_platform_size")]
    pub size: f64,
    /// Platforms cover x ∈ [start_x, start_x + length], |y| ≤ width/2 [m].
    #[serde(default = "default_start_x")]
    pub start_x: f64,
    #[serde(default = "default_length")]
    pub length: f64,
    #[serde(default = "default_width")]
    pub width: f64,
}

fn default_platform_size() -> f64 {
    0.5
}
fn default_start_x() -> f64 {
    0.6
}
fn default_length() -> f64 {
    12.0
}
fn default_width() -> f64 {
    4.0
}

/// Which physics the Go1 runs on. Training may take the cheaper model; evaluation, the demo, the
/// bridge and the Go2 outside check stay on the full one (docs/training.md reports the gap
/// between the two on the same policy).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhysicsModel {
    /// The Isaac-Gym-like model as derived: every collision pair, the model's solver settings.
    #[default]
    Full,
    /// The training model: the same bodies and geoms; contacts only between the robot and the
    /// terrain (feet on the ground; trunk, thighs and calves for the termination and the
    /// collision penalty), none between the robot's own parts; [`TRAINING_SOLVER`] for the
    /// constraint solver.
    Training,
    /// Exploration (`wtw-sim physics-ceiling --option`): the full model with these `<option>`
    /// attributes in place of its cone and impratio (the time step stays).
    Custom { option: String },
}

/// The training model's solver settings (`<option>` attributes), chosen with
/// `wtw-sim physics-ceiling` (docs/training.md, "Physics model"): MuJoCo's pyramidal friction
/// cone in place of the elliptic one (the Newton solver's cone Hessian was the largest single
/// cost of a rollout), a solver tolerance of 1e-6 in place of 1e-8, at most 5 line-search
/// iterations per Newton step in place of 50.
pub const TRAINING_SOLVER: &str =
    r#"cone="pyramidal" impratio="100" tolerance="1e-6" ls_iterations="5""#;

/// The training model's `<flag>` attributes: no mid-phase (the bounding-volume tree MuJoCo
/// builds per body pair to prune geom pairs). With at most eight primitive geoms per body and
/// only robot–terrain pairs left, testing every geom pair's bounding spheres is cheaper than
/// the tree (`mj_collideTree`/`mj_collideOBB` were ~4 % of trainer CPU). It prunes pairs
/// only, so the contacts found are the same: `wtw-sim physics-ceiling`'s open-loop trot gives the
/// same contacts per step and final height with and without it (docs/training.md, "Throughput").
pub const TRAINING_FLAGS: &str = r#"midphase="disable""#;

impl PhysicsModel {
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(PhysicsModel::Full),
            "train" | "training" => Ok(PhysicsModel::Training),
            other => Err(format!("unknown physics model {other:?} (full | training)")),
        }
    }

    /// `xml` (the robot file) with this model's `<option>`.
    fn apply(&self, xml: String) -> Result<String, String> {
        const OPTION: &str = r#"<option timestep="0.005" cone="elliptic" impratio="100"/>"#;
        if !xml.contains(OPTION) {
            return Err("the embedded Go1 MJCF lacks its <option>".into());
        }
        let extra = match self {
            PhysicsModel::Full => return Ok(xml),
            PhysicsModel::Training => TRAINING_SOLVER,
            PhysicsModel::Custom { option } => option,
        };
        if extra.contains(['<', '>', '/']) {
            return Err(format!("physics option {extra:?} must be bare attributes"));
        }
        let option = match self {
            PhysicsModel::Training => {
                format!(r#"<option timestep="0.005" {extra}><flag {TRAINING_FLAGS}/></option>"#)
            }
            _ => format!(r#"<option timestep="0.005" {extra}/>"#),
        };
        let xml = xml.replacen(OPTION, &option, 1);
        if matches!(self, PhysicsModel::Training) {
            // contype 2 / conaffinity 1 on the robot, 1/1 on the terrain: robot–terrain pairs
            // pass MuJoCo's filter (1 & 1), robot–robot pairs do not (2 & 1 both ways).
            return Ok(xml.replacen(
                r#"<geom friction="1" margin="0.001" condim="3"/>"#,
                r#"<geom friction="1" margin="0.001" condim="3" contype="2" conaffinity="1"/>"#,
                1,
            ));
        }
        Ok(xml)
    }
}

/// The full MJCF text: the Go1 on `terrain`. Platform heights come from `seed`, so a seed gives
/// the same course every time.
pub fn go1_scene(terrain: &Terrain, seed: u64) -> Result<String, String> {
    go1_scene_on(terrain, seed, &PhysicsModel::Full)
}

/// [`go1_scene`] on the given physics model.
pub fn go1_scene_on(
    terrain: &Terrain,
    seed: u64,
    physics: &PhysicsModel,
) -> Result<String, String> {
    if !(terrain.friction.is_finite() && terrain.friction > 0.0) {
        return Err(format!(
            "terrain friction must be > 0, got {}",
            terrain.friction
        ));
    }
    let mu = terrain.friction;
    let mut geoms = format!(
        "<geom name=\"floor\" type=\"plane\" size=\"0 0 0.05\" priority=\"2\" condim=\"3\" friction=\"{mu} 0.005 0.0001\" material=\"floor_grid\"/>\n"
    );
    if let Some(p) = &terrain.platforms {
        let valid = [p.max_height, p.size, p.start_x, p.length, p.width]
            .iter()
            .all(|v| v.is_finite())
            && p.max_height >= 0.0
            && p.max_height <= 0.5
            && p.size >= 0.1
            && p.length > 0.0
            && p.width > 0.0
            && (p.length / p.size) * (p.width / p.size) <= 20_000.0;
        if !valid {
            return Err(format!("terrain platforms out of range: {p:?}"));
        }
        let mut rng = crate::rng::SplitMix64::new(seed ^ 0x7e44_a1b0_5eed);
        let nx = (p.length / p.size).ceil() as usize;
        let ny = (p.width / p.size).ceil() as usize;
        let half = p.size / 2.0;
        for i in 0..nx {
            for j in 0..ny {
                let h = rng.uniform() * p.max_height;
                if h < 1e-4 {
                    continue;
                }
                let x = p.start_x + half + i as f64 * p.size;
                let y = -p.width / 2.0 + half + j as f64 * p.size;
                geoms.push_str(&format!(
                    "<geom name=\"platform_{i}_{j}\" type=\"box\" pos=\"{x:.4} {y:.4} {:.5}\" size=\"{half:.4} {half:.4} {:.5}\" priority=\"2\" condim=\"3\" friction=\"{mu} 0.005 0.0001\" rgba=\"0.55 0.45 0.35 1\"/>\n",
                    h / 2.0,
                    h / 2.0
                ));
            }
        }
    }
    if !GO1_ISAAC_MJCF.contains(TERRAIN_MARKER) {
        return Err("the embedded Go1 MJCF lacks its terrain marker".into());
    }
    physics.apply(
        GO1_ISAAC_MJCF
            .replacen(TERRAIN_MARKER, &geoms, 1)
            .replacen("<worldbody>", VISUALS, 1)
            .replacen(
                "<geom group=\"3\" type=\"capsule\"/>",
                // Group 2 is drawn by default (3 is not); MuJoCo collides by contype/conaffinity,
                // never by group.
                "<geom group=\"2\" type=\"capsule\" rgba=\"0.85 0.5 0.15 1\"/>",
                1,
            ),
    )
}
