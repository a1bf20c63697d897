//! `wtw-sim run --video`: offscreen rendering on this headless machine (EGL + Mesa), a GIF with
//! the expected frames, a moving robot, and a simulation the video does not change.

use wtw_sim::policy::PolicySpec;
use wtw_sim::runner::{run, RunConfig};
use wtw_sim::scenario::Scenario;
use wtw_sim::video::{read_gif, VideoConfig};

fn trot_run(video: Option<VideoConfig>) -> wtw_sim::runner::RunResult {
    let spec = PolicySpec::parse("default", None).unwrap();
    let mut cfg = RunConfig::new(Scenario::load("trot").unwrap());
    cfg.seconds = Some(2.0);
    cfg.seed = 3;
    cfg.video = video;
    run(spec.policy().unwrap(), &cfg).unwrap()
}

#[test]
fn a_rendered_run_has_its_frames_shows_the_robot_moving_and_changes_nothing() {
    let dir = std::env::temp_dir().join(format!("wtw-video-{}", std::process::id()));
    let path = dir.join("trot.gif");
    let with = trot_run(Some(VideoConfig::new(&path)));
    let without = trot_run(None);
    // Rendering reads the state only: the same seed gives the same run, bit for bit.
    assert_eq!(
        serde_json::to_string(&with.metrics).unwrap(),
        serde_json::to_string(&without.metrics).unwrap()
    );
    assert_eq!(with.fell_at, without.fell_at);

    let report = with.video.expect("a video report");
    // 2 s at 50 Hz = 100 control ticks, a frame every 2nd (25 fps).
    assert_eq!(report.frames, 50);
    let (w, h, frames) = read_gif(&path).unwrap();
    assert_eq!((w, h), (320, 240));
    assert_eq!(frames.len(), 50);
    let px = |f: &Vec<u8>| f.len() / 4;
    assert!(frames.iter().all(|f| px(f) == 320 * 240));
    // Not blank: many distinct colours in the scene part of the frame.
    let scene = |f: &Vec<u8>| f[4 * 320 * 40..4 * 320 * 200].to_vec();
    let mut colours: Vec<[u8; 3]> = scene(&frames[10])
        .chunks(4)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 20, "{} colours: blank frame", colours.len());
    // The robot moves: frames differ from each other in the scene, not just in the caption.
    let differing = |a: &Vec<u8>, b: &Vec<u8>| {
        scene(a)
            .chunks(4)
            .zip(scene(b).chunks(4))
            .filter(|(x, y)| x != y)
            .count()
    };
    assert!(
        differing(&frames[5], &frames[45]) > 500,
        "the trotting legs change the picture"
    );
    println!(
        "rendered {} frames in {:.2} s ({:.2} s per simulated second)",
        report.frames,
        report.render_s,
        report.render_s / 2.0
    );
}

#[test]
fn a_video_path_the_encoder_cannot_write_is_refused_up_front() {
    let spec = PolicySpec::parse("default", None).unwrap();
    let mut cfg = RunConfig::new(Scenario::load("trot").unwrap());
    cfg.seconds = Some(0.1);
    cfg.video = Some(VideoConfig::new("out/x.mp4"));
    let e = run(spec.policy().unwrap(), &cfg).unwrap_err();
    assert!(e.contains("GIF"), "{e}");
}
