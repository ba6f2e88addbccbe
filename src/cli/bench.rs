//! `headcraft bench`: measured protocols on built-in data. `bench table1` maps its flags
//! onto [`Table1Options`] (a profile, then the overrides), runs
//! [`crate::pipeline::table1::run`] and prints the tables.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use hc_optim::head::HeadModelSpec;

use super::Report;
use super::device::DeviceArg;
use super::progress::Bars;
use crate::pipeline::synth::CoarseHeads;
use crate::pipeline::table1::{Table1Options, Table1Summary, table_markdown};

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// HeadCraft's Table 1 end to end: synthesise, fit, register, train StyleGAN2, sample,
    /// and score it against PCA and the bare template on a held-out set, with intervals.
    Table1(Table1Args),
}

/// Settings presets of `bench table1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Table1Profile {
    /// The protocol sized for 2 CPU cores (the coarse procedural head, 16 + 12 subjects).
    Cpu,
    /// A few heads and steps of everything (minutes; checks the plumbing, not the claim).
    Tiny,
}

#[derive(Debug, Args)]
pub struct Table1Args {
    /// Output folder: new or empty, or a previous run's with `--resume`.
    #[arg(long, default_value = "table1-out")]
    pub out: PathBuf,
    /// Continue the run in `--out` (same options): finished datasets, registrations and
    /// training checkpoints are kept.
    #[arg(long)]
    pub resume: bool,
    /// Settings preset; the flags below override it.
    #[arg(long, value_enum, default_value = "cpu")]
    pub profile: Table1Profile,
    /// The head model (default: the profile's, `procedural-coarse`).
    #[arg(long)]
    pub model: Option<HeadModelSpec>,
    /// Training subjects (one neutral scan each).
    #[arg(long)]
    pub train_subjects: Option<usize>,
    /// Held-out reference subjects (at least 2).
    #[arg(long)]
    pub reference_subjects: Option<usize>,
    /// Pixel pitch of the virtual scanner, millimetres (the scans' density).
    #[arg(long)]
    pub scan_pixel_mm: Option<f32>,
    /// Uniform Butterfly levels of the ground truth and the registration template.
    #[arg(long)]
    pub dense_levels: Option<u32>,
    /// Stage-1 Adam iterations.
    #[arg(long)]
    pub stage1_iterations: Option<usize>,
    /// Stage-2 Adam iterations.
    #[arg(long)]
    pub stage2_iterations: Option<usize>,
    /// Side of the baked offset maps.
    #[arg(long)]
    pub map_resolution: Option<usize>,
    /// Side of the 6-channel training samples (a power of two).
    #[arg(long)]
    pub gan_resolution: Option<usize>,
    /// Thousands of maps shown to the discriminator.
    #[arg(long)]
    pub gan_kimg: Option<f64>,
    /// Minibatch size.
    #[arg(long)]
    pub gan_batch: Option<usize>,
    /// z and w size.
    #[arg(long)]
    pub gan_latent: Option<usize>,
    /// Mapping-network layers.
    #[arg(long)]
    pub gan_mapping_layers: Option<usize>,
    /// Channels at resolution r are min(base / r, max): the base.
    #[arg(long)]
    pub gan_channel_base: Option<usize>,
    /// Channels at resolution r are min(base / r, max): the max.
    #[arg(long)]
    pub gan_channel_max: Option<usize>,
    /// R1 regularisation weight γ.
    #[arg(long)]
    pub gan_r1_gamma: Option<f64>,
    /// Generator learning rate.
    #[arg(long)]
    pub gan_lr_g: Option<f64>,
    /// Discriminator learning rate.
    #[arg(long)]
    pub gan_lr_d: Option<f64>,
    /// x-mirroring augmentation of the training maps.
    #[arg(long)]
    pub gan_mirror: bool,
    /// Heads built per method and seed.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Points per head for the metrics.
    #[arg(long)]
    pub eval_points: Option<usize>,
    /// Side of the JSD occupancy grid.
    #[arg(long)]
    pub jsd_resolution: Option<u32>,
    /// Bootstrap resamples of the reference set.
    #[arg(long)]
    pub resamples: Option<usize>,
    /// Coverage of the reported intervals, in (0, 1).
    #[arg(long)]
    pub level: Option<f64>,
    /// Training seeds (the GAN is trained once per seed).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Skip the control trained on the ground-truth maps.
    #[arg(long)]
    pub no_truth_control: bool,
    /// Surface iterations of the fit that gives each training scan its coarse head.
    #[arg(long)]
    pub fit_iterations: Option<usize>,
    /// Register from the ground-truth coarse heads (an oracle, for ablations).
    #[arg(long, conflicts_with = "fit_iterations")]
    pub oracle_coarse: bool,
    /// Seed of the data and the first training run.
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl Table1Args {
    /// The options the flags ask for: the profile's, overridden by the flags.
    pub fn options(&self) -> Table1Options {
        let mut o = match self.profile {
            Table1Profile::Cpu => Table1Options::cpu(),
            Table1Profile::Tiny => Table1Options::tiny(),
        };
        fn set<T: Clone>(field: &mut T, flag: &Option<T>) {
            if let Some(v) = flag {
                *field = v.clone();
            }
        }
        set(&mut o.model, &self.model);
        set(&mut o.train_subjects, &self.train_subjects);
        set(&mut o.reference_subjects, &self.reference_subjects);
        set(&mut o.scan_pixel_mm, &self.scan_pixel_mm);
        set(&mut o.dense_levels, &self.dense_levels);
        set(&mut o.stage1_iterations, &self.stage1_iterations);
        set(&mut o.stage2_iterations, &self.stage2_iterations);
        set(&mut o.map_resolution, &self.map_resolution);
        set(&mut o.gan_resolution, &self.gan_resolution);
        set(&mut o.gan.kimg, &self.gan_kimg);
        set(&mut o.gan.batch, &self.gan_batch);
        set(&mut o.gan.latent, &self.gan_latent);
        set(&mut o.gan.mapping_layers, &self.gan_mapping_layers);
        set(&mut o.gan.channel_base, &self.gan_channel_base);
        set(&mut o.gan.channel_max, &self.gan_channel_max);
        set(&mut o.gan.r1_gamma, &self.gan_r1_gamma);
        set(&mut o.gan.lr_g, &self.gan_lr_g);
        set(&mut o.gan.lr_d, &self.gan_lr_d);
        o.gan.mirror |= self.gan_mirror;
        set(&mut o.samples, &self.samples);
        set(&mut o.eval_points, &self.eval_points);
        set(&mut o.jsd_resolution, &self.jsd_resolution);
        set(&mut o.resamples, &self.resamples);
        set(&mut o.level, &self.level);
        set(&mut o.seeds, &self.seeds);
        set(&mut o.seed, &self.seed);
        o.truth_control &= !self.no_truth_control;
        if let Some(iterations) = self.fit_iterations {
            o.coarse = CoarseHeads::Fitted { iterations };
        }
        if self.oracle_coarse {
            o.coarse = CoarseHeads::Truth;
        }
        o
    }
}

impl Report for Table1Summary {
    fn text(&self) -> String {
        let mut t = format!(
            "Table 1 written to {} in {:.0} s\n\n",
            self.out.display(),
            self.seconds
        );
        for table in &self.tables {
            t += &table_markdown(table);
            t.push('\n');
        }
        t += &format!("report: {}", self.out.join("table1.md").display());
        t
    }
}

pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Table1(args) => {
            let options = args.options();
            // The training options' own names, as `train` reports them.
            let renamed = [
                ("lr_g", "gan-lr-g"),
                ("lr_d", "gan-lr-d"),
                ("kimg", "gan-kimg"),
            ];
            options
                .validate()
                .map_err(|e| super::out_of_range(&e, &renamed))?;
            let device = args.device.open()?;
            let summary = crate::pipeline::table1::run(
                &options,
                &args.out,
                args.resume,
                &device,
                &Bars::new(),
            )
            .map_err(|e| super::flag_named(e, &renamed))?;
            // The summary records its device itself.
            summary.print(args.json)
        }
    }
}
