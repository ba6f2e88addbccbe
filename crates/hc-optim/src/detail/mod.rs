//! Detailed, animatable heads from UV offset maps (HeadCraft §3.3 and the official
//! post-processing, `docs/method.md` §1 and §6).
//!
//! - [`dense`]: the dense template of any coarse head (subdivision, transferred layout,
//!   carried regions) and the re-derivation of dense vertices for a posed or re-shaped
//!   coarse mesh of the same topology;
//! - [`apply`]: 6 → 3 channel reassembly, light smoothing of the face half, sampling a map
//!   at the dense UVs;
//! - [`smooth`]: Laplacian smoothing on a vertex subset, seam bands, region pre-smoothing;
//! - [`frames`]: per-vertex tangent frames; displacements carried by them;
//! - [`animate`]: parameter statistics, random identities and expression sequences, and
//!   [`animate::DetailedHead`], which poses a detailed head through any parameters.
//!
//! [`DetailConfig`] holds every step's setting; its default is the official pipeline's.

pub mod animate;
pub mod apply;
pub mod dense;
pub mod frames;
pub mod smooth;

use hc_geom::subdiv::SubdivisionParams;
use serde::{Deserialize, Serialize};

pub use animate::{
    DetailedHead, HeadStatistics, PERFORMANCE, blendshape_sequence, expression_sequence,
    random_params,
};
pub use apply::{apply_map, reassemble_map, smooth_face_half};
pub use dense::{DenseTemplate, Derivation};
pub use frames::{from_local, tangent_frames, to_local};
pub use smooth::{dilate, presmooth, seam_band, seam_jump, smooth_subset};

/// One region pre-smoothing pass: vertices in any of `regions` and in none of `minus`
/// get `iterations` of uniform Laplacian smoothing (λ = 1), the rest stay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionSmoothing {
    pub regions: Vec<String>,
    #[serde(default)]
    pub minus: Vec<String>,
    pub iterations: usize,
}

/// Every post-processing step of sampling, as the official pipeline does it by default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetailConfig {
    /// How the coarse head is subdivided (thresholds in working units). Default:
    /// HeadCraft's adaptive Butterfly (3 passes, edges > 0.2).
    pub subdivision: SubdivisionParams,
    /// Working units per FLAME metre (120), where the subdivision thresholds apply.
    pub working_scale: f32,
    /// Rings the seam band is dilated by (official: 10).
    pub seam_rings: usize,
    /// Uniform Laplacian iterations on the seam band (official: 10; 0 turns it off).
    pub seam_iterations: usize,
    /// Smooth only the sampled offsets on the seam band (the template stays) instead of
    /// the positions as the official code does (which also smooths the template there).
    pub seam_smooth_offsets: bool,
    /// Region pre-smoothing of the dense template, in order (official: scalp ∪ neck 10,
    /// face minus features 5, lips 3). Regions the template lacks are skipped and reported.
    pub presmooth: Vec<RegionSmoothing>,
    /// Light smoothing of the face (left) half of the map: 2×2 average pool, then bilinear
    /// ×2 (official: on).
    pub smooth_face: bool,
    /// Dense vertices of a posed head: re-run the subdivision operator (default) or the
    /// official barycentric lookup in the coarse triangles.
    pub derivation: Derivation,
    /// Side of the reassembled map; `None`: twice a training sample's side (its
    /// `[S, 2S]` halves keep their horizontal texels), a 3-channel map's own.
    pub map_resolution: Option<usize>,
}

impl Default for DetailConfig {
    fn default() -> Self {
        let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        DetailConfig {
            subdivision: SubdivisionParams::HEADCRAFT,
            working_scale: 120.0,
            seam_rings: 10,
            seam_iterations: 10,
            seam_smooth_offsets: false,
            presmooth: vec![
                RegionSmoothing {
                    regions: s(&["scalp", "neck"]),
                    minus: vec![],
                    iterations: 10,
                },
                RegionSmoothing {
                    regions: s(&["face"]),
                    minus: s(&["eye_region", "nose", "lips", "mouth"]),
                    iterations: 5,
                },
                RegionSmoothing {
                    regions: s(&["lips"]),
                    minus: vec![],
                    iterations: 3,
                },
            ],
            smooth_face: true,
            derivation: Derivation::Subdivision,
            map_resolution: None,
        }
    }
}

impl DetailConfig {
    /// No post-processing at all: the map's offsets added to the raw dense template (what
    /// reproduces a registration from its own map).
    pub fn raw(subdivision: SubdivisionParams) -> Self {
        DetailConfig {
            subdivision,
            seam_iterations: 0,
            presmooth: vec![],
            smooth_face: false,
            ..Default::default()
        }
    }
}
