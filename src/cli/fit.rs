//! `headcraft fit`: fit a head model to a scan (the FLAME fit of the pipeline); the flags
//! become [`FitOptions`] and [`crate::pipeline::fit`] does the work.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use super::Report;
use super::device::DeviceArg;
use super::model_arg::ModelArg;
use super::progress::Bars;
use crate::pipeline::fit::{FitOptions, FitSummary, LandmarkSource, fit_scan, write_fit};
use crate::pipeline::output::NewOutput;

#[derive(Debug, Args)]
pub struct FitArgs {
    /// The scan: a PLY or OBJ mesh or point set, in metres.
    #[arg(long)]
    pub scan: PathBuf,
    /// Output folder: `flame.ply` (the fitted head), `fit.json`, `loss.csv`, `preview.png`.
    #[arg(long)]
    pub out: PathBuf,
    /// Landmarks `[K, 3]` (.npy, metres) on the scan, a row of NaN for each one not
    /// observed: 68 (iBUG), 51 (iBUG without the jaw contour) or, with
    /// --landmark-embedding, any K. Default: `landmarks.npy` beside the scan, if there is one.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Where each of the K landmarks lies on the model: `.npz` (`lmk_faces_idx`,
    /// `lmk_bary_coords`, as FLAME's static embedding) or `.json` (`faces`, `barycentrics`).
    #[arg(long)]
    pub landmark_embedding: Option<PathBuf>,
    /// Ignore landmarks (initialise by trimmed ICP from many rotations).
    #[arg(long, conflicts_with_all = ["landmarks", "landmark_embedding"])]
    pub no_landmarks: bool,
    /// Adam iterations on landmarks only.
    #[arg(long, default_value_t = 100)]
    pub landmark_iterations: usize,
    /// Adam iterations with the surface terms.
    #[arg(long, default_value_t = 200)]
    pub iterations: usize,
    /// Estimate a scale from the landmarks (for scans not in metres).
    #[arg(long)]
    pub estimate_scale: bool,
    /// Model regions the surface terms use, comma-separated (`all`: the whole head). The
    /// default ignores scalp, ears and neck, which hair may cover.
    #[arg(long, default_value = "face")]
    pub regions: String,
    #[command(flatten)]
    pub model: ModelArg,
    /// Fit the scan as it is, without preparing it first (welding, dropping degenerate,
    /// non-manifold and long-edge faces, small components, isolated vertices, outliers).
    #[arg(long)]
    pub no_scan_cleanup: bool,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl Report for FitSummary {
    fn text(&self) -> String {
        let gt = self.ground_truth_errors.as_ref().map_or(String::new(), |g| {
            format!(
                "\n  vs ground truth: identity RMS {:.3}, expression RMS {:.3}, pose max {:.4} rad, \
                 translation {:.2} mm",
                g.shape_rms, g.expression_rms, g.pose_max_abs, g.translation_mm
            )
        });
        format!(
            "fitted {} -> {}\n  loss {:.4} -> {:.4} over {} iterations{}\n  scan to fit: median \
             {:.2} mm, 90% {:.2} mm{gt}",
            self.scan.display(),
            self.out.display(),
            self.loss_first,
            self.loss_last,
            self.iterations,
            if self.used_landmarks {
                format!(
                    " (landmark init, {} of {} observed)",
                    self.landmarks_observed, self.landmarks_given
                )
            } else {
                " (ICP init)".to_string()
            },
            self.scan_to_fit_median_mm,
            self.scan_to_fit_p90_mm
        )
    }
}

impl FitArgs {
    /// The pipeline's options.
    pub fn options(&self) -> anyhow::Result<FitOptions> {
        if self.landmark_embedding.is_some()
            && self.landmarks.is_none()
            && !self.scan.with_file_name("landmarks.npy").is_file()
        {
            bail!(
                "--landmark-embedding needs landmarks (--landmarks, or landmarks.npy beside the scan)"
            );
        }
        if self.iterations == 0 && (self.no_landmarks || self.landmark_iterations == 0) {
            bail!("no iterations to run (--iterations 0 without landmarks)");
        }
        Ok(FitOptions {
            scan: self.scan.clone(),
            landmarks: match (&self.landmarks, self.no_landmarks) {
                (Some(p), _) => LandmarkSource::File(p.clone()),
                (None, true) => LandmarkSource::Ignored,
                (None, false) => LandmarkSource::Beside,
            },
            landmark_embedding: self.landmark_embedding.clone(),
            landmark_iterations: self.landmark_iterations,
            iterations: self.iterations,
            estimate_scale: self.estimate_scale,
            regions: match self.regions.trim() {
                "all" | "" => Vec::new(),
                list => list.split(',').map(|r| r.trim().to_string()).collect(),
            },
            scan_cleanup: !self.no_scan_cleanup,
        })
    }
}

pub fn run(args: &FitArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    NewOutput::check(&args.out)?;
    let opened = args.device.open()?;
    let dev = opened.device.clone();
    let model = args.model.load(&dev)?;
    let mut fitted = fit_scan(&model, &options, &dev, &Bars::new())?;
    fitted.summary.out = args.out.clone();
    // Staged beside the output folder and renamed into place once complete.
    let claimed = NewOutput::prepare(&args.out)?;
    write_fit(claimed.staging(), &fitted)?;
    claimed.commit()?;
    fitted.summary.print_on(args.json, &opened)
}
