//! The simulated camera's noise settings (`[noise]` of a workcell config) and their named
//! presets: plain numbers; `sim::noise` applies them to rendered frames.
use super::BadValue;

/// Noise settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    /// Grey-level noise of RGB (σ, 0–255 scale).
    pub pixel_sigma: f64,
    /// Depth noise at 1 m (σ, mm); it grows with the square of the range.
    pub depth_sigma_1m: f64,
    /// Depth bias at the image's bottom (near) edge (mm, positive = too far).
    pub bias_near_mm: f64,
    /// Depth bias at the image's top (far) edge (mm).
    pub bias_far_mm: f64,
    /// The sensor's range scale error: depth reads (1 + this) × the true range (the L515's
    /// data sheet allows ±5 mm at 1 m). The board's depth correction takes it out at the board;
    /// above the board, nearer the camera, it is left (the volume calibration fits it).
    pub range_scale: f64,
    /// Zero depth where neighbouring depths jump by more than this (mm); 0 turns holes off.
    pub hole_jump_mm: f64,
    /// Zero depth where the surface is seen more obliquely than this (degrees from its normal:
    /// an L515 gets too little light back from grazing faces); 0 turns it off.
    pub grazing_deg: f64,
    /// The fraction of the pixels on a depth edge (a neighbour more than
    /// [`MIXED_JUMP_MM`] nearer or farther) that return a depth between the two sides.
    pub mixed_fraction: f64,
    /// The baseline (mm) between the camera and its emitter or second imager, along +u: the
    /// background beside a raised edge that it cannot see has no depth (0 = off).
    pub shadow_baseline_mm: f64,
    /// Depth quantisation step (mm; 0 = the format's own count).
    pub quant_mm: f64,
    /// Exposure: the image is `1 + exposure` times as bright (−0.25 dim, +0.25 bright).
    pub exposure: f64,
    /// White balance: gains of R, G, B.
    pub white_balance: [f64; 3],
    /// Brightness across the image: ×(1 − g/2) at the left edge to ×(1 + g/2) at the right.
    pub gradient: f64,
    /// How dark the blocks' soft shadows on the board are: the fraction of the board's light
    /// lost where the lamp is wholly hidden (0 = no shadows). Drawn by the renderer.
    pub shadow: f64,
    /// Strength of a white highlight of the lamp on the blocks' top faces (0 = matt paint, 1 =
    /// a full-white peak). Drawn by the renderer.
    pub specular: f64,
    /// Seed.
    pub seed: u64,
}

/// A neighbour this much nearer or farther makes a pixel an edge pixel for mixing (mm).
pub const MIXED_JUMP_MM: f64 = 8.0;

/// The named presets (`[noise] preset = "…"`), for help and errors.
pub const PRESETS: [&str; 5] = ["ideal", "default", "l515", "d435", "harsh"];

impl NoiseModel {
    /// No noise at all.
    pub const OFF: NoiseModel = NoiseModel {
        pixel_sigma: 0.0,
        depth_sigma_1m: 0.0,
        bias_near_mm: 0.0,
        bias_far_mm: 0.0,
        range_scale: 0.0,
        hole_jump_mm: 0.0,
        grazing_deg: 0.0,
        mixed_fraction: 0.0,
        shadow_baseline_mm: 0.0,
        quant_mm: 0.0,
        exposure: 0.0,
        white_balance: [1.0, 1.0, 1.0],
        gradient: 0.0,
        shadow: 0.0,
        specular: 0.0,
        seed: 0,
    };

    /// A named preset (see [`PRESETS`] and the book's "The camera and its calibration from the tags"), or why not.
    pub fn preset(name: &str, seed: u64) -> Result<NoiseModel, BadValue> {
        let base = NoiseModel {
            seed,
            ..NoiseModel::OFF
        };
        Ok(match name {
            "ideal" => base,
            // The old model: mild noise, holes at every depth jump.
            "legacy" => NoiseModel::default_with_seed(seed),
            // An L515 at 1 m as the lab's own numbers describe it (σ 1 mm, the 13 → 1 mm bias,
            // 0.25 mm steps), ToF flying pixels on half the edge pixels, no holes at the edges.
            "l515" => NoiseModel {
                pixel_sigma: 2.0,
                depth_sigma_1m: 1.0,
                bias_near_mm: 13.0,
                bias_far_mm: 1.0,
                range_scale: 0.003,
                grazing_deg: 80.0,
                mixed_fraction: 0.5,
                quant_mm: 0.25,
                gradient: 0.1,
                shadow: 0.35,
                ..base
            },
            // The harder default: the L515 with more depth noise and every edge pixel mixed.
            "default" => NoiseModel {
                pixel_sigma: 2.0,
                depth_sigma_1m: 1.5,
                bias_near_mm: 13.0,
                bias_far_mm: 1.0,
                range_scale: 0.004,
                grazing_deg: 80.0,
                mixed_fraction: 0.8,
                quant_mm: 0.25,
                gradient: 0.15,
                shadow: 0.35,
                specular: 0.3,
                ..base
            },
            // A D435 at 1 m: stereo, a 50 mm baseline (occlusion shadows), σ ≈ 2.5 mm, 1 mm depth
            // units, little bias, some mixed pixels.
            "d435" => NoiseModel {
                pixel_sigma: 3.0,
                depth_sigma_1m: 2.5,
                bias_near_mm: 3.0,
                bias_far_mm: 1.0,
                range_scale: 0.01,
                grazing_deg: 80.0,
                mixed_fraction: 0.3,
                shadow_baseline_mm: 50.0,
                quant_mm: 1.0,
                gradient: 0.1,
                shadow: 0.35,
                ..base
            },
            // Everything at once, worse: σ 3 mm, shadows, every edge mixed, a dim warm image.
            "harsh" => NoiseModel {
                pixel_sigma: 4.0,
                depth_sigma_1m: 3.0,
                bias_near_mm: 15.0,
                bias_far_mm: 2.0,
                range_scale: 0.012,
                grazing_deg: 75.0,
                mixed_fraction: 1.0,
                shadow_baseline_mm: 50.0,
                quant_mm: 1.0,
                exposure: -0.25,
                white_balance: [1.15, 1.0, 0.8],
                gradient: 0.3,
                shadow: 0.5,
                specular: 0.6,
                ..base
            },
            other => {
                return Err(BadValue(format!(
                    "noise preset {other:?}: use {}",
                    PRESETS.join(", ")
                )));
            }
        })
    }

    /// The default: what an L515 looks like to the lab.
    pub fn default_with_seed(seed: u64) -> NoiseModel {
        NoiseModel {
            pixel_sigma: 2.0,
            depth_sigma_1m: 1.0,
            bias_near_mm: 13.0,
            bias_far_mm: 1.0,
            hole_jump_mm: 15.0,
            grazing_deg: 78.0,
            seed,
            ..NoiseModel::OFF
        }
    }
}
