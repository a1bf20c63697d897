//! Writes the inputs for the C/C++ examples: `policy.wtwb` (the real adaptation module and the
//! stand-in body in one blob) and `ticks.bin`, a recorded 300-tick session (gait switches, a NaN
//! sensor fault, a reset) with the targets and status the Rust side produced for each tick.
//!
//! `cargo run -p wtw-capi --example record -- OUT_DIR [standin|trot-small|gaits]`: the published
//! shape with the stand-in body (default), the project's first trained policy
//! (`policies/go1-trot-small`, the 5-frame shape), or a multi-gait campaign export
//! (`policies/go1-gaits`, the 15-frame shape).
//!
//! `ticks.bin`: "WTWT", u32 LE count, then `count` × `Tick` (repr(C), host byte order).

use std::io::Write;
use std::path::PathBuf;
use wtw_capi::{WtwCommand, WtwController, WtwSensors, WtwStatus, WtwTargets};
use wtw_core::weights::owned::OwnedTensors;
use wtw_core::{Command, ControllerOptions, GaitPreset, GO1_WTW};

#[repr(C)]
#[derive(Clone, Copy)]
struct Tick {
    /// 0 = step, 1 = reset.
    kind: i32,
    status: i32,
    sensors: WtwSensors,
    command: WtwCommand,
    targets: WtwTargets,
}

fn main() {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "target/capi".into()),
    );
    std::fs::create_dir_all(&out).unwrap();
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data");
    let blob = match std::env::args().nth(2).as_deref() {
        Some("trot-small") => {
            std::fs::read(data.join("../../policies/go1-trot-small/policy.wtwb")).unwrap()
        }
        Some("gaits") => std::fs::read(data.join("../../policies/go1-gaits/policy.wtwb")).unwrap(),
        Some("standin") | None => {
            let mut all = OwnedTensors::from_file(
                &data.join("wtw-pretrain-v0/wtw_adaptation_module.safetensors"),
            )
            .unwrap();
            all.extend(
                OwnedTensors::from_file(
                    &data.join("wtw-standin-body/wtw_standin_body.safetensors"),
                )
                .unwrap(),
            );
            all.to_blob().unwrap()
        }
        Some(other) => panic!("record: {other:?}: expected standin, trot-small or gaits"),
    };
    std::fs::write(out.join("policy.wtwb"), &blob).unwrap();

    let mut c = WtwController::new(&blob, ControllerOptions::default()).unwrap();
    let mut ticks = Vec::new();
    let default = GO1_WTW.default_pose_sdk();
    ticks.push(Tick {
        kind: 1,
        status: 0,
        sensors: WtwSensors::default(),
        command: WtwCommand::default(),
        targets: c.reset(),
    });
    for k in 1..300i64 {
        if k == 270 {
            let targets = c.reset();
            ticks.push(Tick {
                kind: 1,
                status: 0,
                sensors: WtwSensors::default(),
                command: WtwCommand::default(),
                targets,
            });
            continue;
        }
        let t = k as f32 * 0.02;
        let mut s = WtwSensors {
            quat: [1.0, 0.0, 0.0, 0.0],
            accel: [0.0, 0.0, 9.81],
            timestamp_us: k * 20_000,
            ..Default::default()
        };
        for j in 0..12 {
            s.q[j] = default[j] + 0.1 * (3.0 * t + j as f32).sin();
            s.qd[j] = 0.3 * (3.0 * t + j as f32).cos();
        }
        s.rpy = [0.05 * (t).sin(), 0.03 * (0.7 * t).cos(), 0.2 * t];
        if k == 250 {
            s.q[5] = f32::NAN; // a bad joint reading: the controller must fault to damping
        }
        let gait = [GaitPreset::Trot, GaitPreset::Pronk, GaitPreset::Bound][(k / 100) as usize % 3];
        let cmd = Command {
            vx: 0.8 * (0.5 * t).sin(),
            frequency: 2.0 + (k % 100) as f32 / 50.0,
            ..Command::IDLE_TROT
        }
        .with_gait(gait);
        let command = WtwCommand {
            values: cmd.to_array(),
        };
        let targets = c.step(&s, &command);
        let status = if c.fault().is_some() {
            WtwStatus::ErrFaulted
        } else {
            WtwStatus::Ok
        } as i32;
        ticks.push(Tick {
            kind: 0,
            status,
            sensors: s,
            command,
            targets,
        });
    }
    let mut f = std::fs::File::create(out.join("ticks.bin")).unwrap();
    f.write_all(b"WTWT").unwrap();
    f.write_all(&(ticks.len() as u32).to_le_bytes()).unwrap();
    for t in &ticks {
        // SAFETY: Tick is repr(C) plain data; its bytes are written as they are in memory.
        let bytes = unsafe {
            std::slice::from_raw_parts(t as *const Tick as *const u8, std::mem::size_of::<Tick>())
        };
        f.write_all(bytes).unwrap();
    }
    eprintln!(
        "wrote policy.wtwb ({} bytes) and {} ticks to {}",
        blob.len(),
        ticks.len(),
        out.display()
    );
}
