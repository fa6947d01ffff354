//! KITTI: a real car's IMU and GPS fused by the error-state INS, with every
//! other GPS fix held out and scored.
//!
//! ```text
//! cargo run --release --example kitti_ins -- DIR
//! ```
//!
//! reads `DIR/KittiEquivBiasedImu.txt`, `DIR/KittiEquivBiasedImu_metadata.txt`
//! and `DIR/KittiGps_converted.txt` (a KITTI drive as GTSAM ships it); with
//! no argument, `../shared/data/kitti` if that folder exists. Columns are
//! found by their header names; a missing file or column, a short line, a
//! cell that is not a finite number, time that does not move forward, a
//! noise figure that is not positive or too few fixes is a typed error
//! naming the file and line. The logic is in `examples/lab/kitti_ins.rs`.
//!
//! # The data and its frames
//!
//! - **IMU**, 100 Hz for 471 s, body axes x forward, y left, z up (FLU:
//!   the accelerometer reads +9.8 m/s² on z at rest, the lateral specific
//!   force has the sign of the yaw rate in turns, and a positive z rate
//!   turns the GPS track counter-clockwise). The drone crate's body is FRD,
//!   so both vectors become `(x, -y, -z)`. A sample's reading is held over
//!   the interval ending at its time stamp (as GTSAM's KITTI example
//!   integrates it); the first row's `dt` is its own time stamp, so that row
//!   only starts the clock. Eight stretches of about 1.6 s lie exactly on
//!   straight lines in all six channels: dropouts the logger filled in by
//!   interpolation (detected, not assumed).
//! - **GPS**, 470 fixes at 1 Hz, local metric, z up: taken as ENU and
//!   mapped to NED as `(n, e, d) = (y, x, -z)`. With no magnetometer
//!   nothing depends on where north really is: any right-handed z-up frame
//!   maps to a right-handed z-down one this way. Every fix time is an IMU
//!   sample time; each fix is fused at its own time (the sample is split
//!   there). No lever arm (the metadata's body offsets are zero).
//! - **Noise figures**: `AccelerometerSigma` 0.01 and `GyroscopeSigma`
//!   1.75e-4 are continuous-time densities (m/s²/√Hz, rad/s/√Hz): GTSAM
//!   passes their squares as `accelerometerCovariance` / `gyroscopeCovariance`,
//!   which its preintegration divides by `dt`; they also match the data's
//!   own sample-to-sample scatter (0.005-0.009 m/s²/√Hz). The bias sigmas
//!   are per IMU sample (GTSAM's example grows the bias by `√n σ` over `n`
//!   samples), so they become densities `σ / √dt`: 1.67e-3 m/s³/√Hz and
//!   2.9e-5 rad/s²/√Hz.
//!
//! # What runs
//!
//! `estim::drone::Strapdown` under `Eskf`, 23 states, the magnetic and wind
//! states frozen (`Eskf::freeze`; no magnetometer, no airspeed; the
//! strapdown's `Learning` gives them no process noise). Fixes 0, 2, 4, …
//! are fused, 1, 3, …, 469 held out (the split behind the reference).
//!
//! - **The start** uses the data alone, causally: at the second kept fix,
//!   position that fix, velocity the displacement from the first kept fix
//!   (σ 2 m/s), heading its direction (σ 29°), roll and pitch from the mean
//!   accelerometer reading between the two fixes (σ 5.7°), biases zero
//!   (σ 0.3°/s, 0.2 m/s²). The first held-out fix lies before the start,
//!   so the methods are compared on the other 234.
//! - **Filled IMU stretches** carry no information about the motion within
//!   them. What a linear fill misses is measured on the drive's own real
//!   samples (every 1.6 s window replaced by its chord: 0.57 m/s and
//!   0.059 rad RMS on the worst axis) and given to the filled samples as
//!   extra white noise. Without it, the first fill throws the vertical
//!   channel 3 m off, the 5 σ gate then rejects the GPS and the run is lost
//!   (60 m RMSE).
//! - **GPS noise** by maximum likelihood on the kept fixes: EM over the
//!   RTS-smoothed run, `R = mean[(z - p_s)(z - p_s)ᵀ + P_s]` (Shumway and
//!   Stoffer 1982), from PX4's defaults until it moves by under 1 %: 0.094 m
//!   horizontal and 0.065 m vertical after 9 rounds. The held-out fixes never
//!   enter it. (As a check only, from all fixes: white noise would show in
//!   their third differences at 1 Hz, which bound it at 0.14 m horizontally,
//!   consistent, but at 0.024 m vertically, so the vertical figure also
//!   holds model error.) The result is not fragile: fixed at PX4's 0.5 m
//!   the causal error is 0.37 m, at 1 m 0.53 m.
//! - **Horizontal and height fused apart** (`GpsHorizontal`, `GpsDown` in
//!   the example, analytic `H`), each with PX4's 5 σ gate, as PX4 EKF2
//!   fuses them: one bad component must not throw the whole fix away.
//!   After 3 fixes in a row rejected, the next is fused regardless (PX4
//!   resets to GPS after its timeout).
//! - **Non-holonomic constraint** (`estim::drone::NonHolonomic`, a
//!   `Measurement` of the body-frame lateral and vertical velocity, zero for
//!   a car whose wheels neither slide nor leave the road): σ 0.2 m/s lateral
//!   and 0.1 m/s vertical for an ordinary car, correlated over 1 s, fused
//!   every 0.1 s with σ × √10; a separate row, with the GPS noise above.
//! - **RTS smoother** over the run, one step per interval between updates
//!   (the IMU predictions in between composed into one transition), so the
//!   smoothed estimate at a held-out fix uses the fixes on both sides:
//!   labelled as using the future.
//!
//! # What it found (this drive)
//!
//! Horizontal RMSE / median at the 234 held-out fixes: the causal filter
//! 0.311 / 0.142 m, with the non-holonomic constraint 0.259 / 0.140 m, the
//! RTS smoother 0.135 / 0.082 m (0.139 / 0.085 m with the constraint),
//! dead reckoning from the same start 48.9 / 23.0 km, and linear
//! interpolation 1.000 / 0.411 m (over all 235 held-out fixes, the last
//! one held at the last kept fix: 1.001 / 0.423 m, the reference's 1.00 /
//! 0.42 m).
//!
//! The innovation check of the GPS filter is in its NIS bands (horizontal
//! 2.22 against 1.75-2.26, vertical 1.08 against 0.83-1.19) and unbiased,
//! but its innovations are correlated (ρ(1) +0.44 and +0.42 at the 2 s
//! between kept fixes): the verdict is "Q too small relative to R (the
//! filter lags)". Errors that last seconds, which a white R and the IMU's
//! white noise do not describe: the GPS's own slowly varying error and the
//! IMU's scale and alignment are the usual suspects; a shaping filter for
//! the GPS error would be the next step, not a larger white Q. The
//! constrained filter's vertical innovations are biased (-0.47 σ): the IMU's
//! z axis is not quite normal to the direction of travel (a pitch mounting
//! offset), which the constraint as written cannot absorb.
//!
//! Nothing here was tuned on the held-out fixes. Probes of other drives
//! with no parameter changed: holding out the even fixes instead, the
//! causal filter gives 0.29 m against interpolation's 0.69 m (before the
//! height was fused apart, 0.61 m); starting 100, 200 or 300 s into the
//! drive (at 200 s in a turn, where the accelerometer's roll is 10° off),
//! 0.35, 0.50 and 0.21 m against 0.70, 0.71 and 0.76 m.
//!
//! Plots: `target/plots/kitti_tracks.svg` (the fused track over the fixes,
//! then dead reckoning), `kitti_errors.svg` (horizontal error at each
//! held-out fix, log scale), `kitti_innovations.svg` (normalised GPS
//! innovations per axis with the ±1.96 band).

use estim_lab::kitti_ins;

use clap::Parser;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// A real car's IMU and GPS (KITTI): the INS scored at the fixes it was not
/// given.
#[derive(Parser)]
struct Args {
    /// The folder holding KittiEquivBiasedImu.txt and the GPS files
    /// (default: the data beside the repository).
    dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let result = match args.dir {
        Some(dir) => kitti_ins::run_on(&dir).map(|(report, _)| report),
        None if Path::new(kitti_ins::DEFAULT_DIR).is_dir() => kitti_ins::run(false),
        None => {
            eprintln!("give DIR (reads DIR/KittiEquivBiasedImu.txt, ...): no data beside the repository");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(report) => {
            report.print();
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("kitti: {e}");
            ExitCode::FAILURE
        }
    }
}
