//! The colour windows fitted on the station (`calib.colours()`): under a light warmer or
//! colder than the one the workcell's windows were written for, a paint's hue moves (yellow
//! toward orange, purple toward red) and may cross into its neighbour's window. With a block of
//! every colour of the palette on the board, the hues of the raised, saturated pixels pile up in
//! one peak per paint; the light moves the peaks but keeps their order around the hue circle,
//! so each peak is the colour whose window it is nearest in that order. Each window keeps its
//! width, centred on its paint's peak, and ends at the emptiest hue between it and a neighbour's
//! peak (so windows never overlap, and the gaps between them, where a cyan or a pink piece is
//! refused, stay). Saturation, value and `white_min` stay as configured.

use super::pixels::{hsv, raised_mask};
use crate::camera::Frame;
use crate::camera::model::CameraPose;
use crate::config::pieces::Colour;
use crate::config::workcell::{BlockVision, ColourRange};
use crate::vision::error::VisionError;
use crate::vision::geometry::DepthCorrection;

/// Hue bins (OpenCV's hue, 0–180, one a bin).
const BINS: usize = 180;

/// Half the width of the hue histogram's smoothing (bins).
const SMOOTH: usize = 2;

/// Peaks closer than this on the hue circle (bins) are one paint.
const PEAK_APART: usize = 6;

/// One colour's fitted window and what it was fitted on.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedColour {
    window: ColourRange,
    peak: f64,
    pixels: usize,
    was: [f64; 2],
}

impl FittedColour {
    /// The fitted window.
    pub fn window(&self) -> &ColourRange {
        &self.window
    }

    /// The hue its paint's pixels pile up at (OpenCV's 0–180).
    pub fn peak(&self) -> f64 {
        self.peak
    }

    /// The raised, saturated pixels of its peak.
    pub fn pixels(&self) -> usize {
        self.pixels
    }

    /// Its window's hues before the fit.
    pub fn was(&self) -> [f64; 2] {
        self.was
    }
}

/// The colour windows of `cfg` fitted to the paints in `frame` (a block of every colour of the
/// palette on the board, seen through `pose` with `corr`), in the palette's order.
pub fn fit_colours(
    frame: &Frame,
    pose: &CameraPose,
    corr: Option<&DepthCorrection>,
    cfg: &BlockVision,
) -> Result<Vec<FittedColour>, VisionError> {
    let (w, h) = (frame.width, frame.height);
    let heights = super::heights(frame, pose, corr);
    let raised = raised_mask(&heights, w, h, cfg.min_height_mm)?;
    let s_min = cfg.colours.iter().map(|c| c.s_min).fold(255.0, f64::min);
    let v_min = cfg.colours.iter().map(|c| c.v_min).fold(255.0, f64::min);
    let mut hist = [0usize; BINS];
    for (i, _) in raised.iter().enumerate().filter(|(_, r)| **r) {
        let (hue, s, v) = hsv(&frame.rgb[3 * i..3 * i + 3]);
        if s >= s_min && v >= v_min {
            hist[(hue.round() as usize) % BINS] += 1;
        }
    }
    // A paint's peak holds at least a quarter of a small cube's top at the camera's height.
    let footprint = frame.intrinsics.fx / pose.position().z.max(1.0);
    let least = ((cfg.cubes.small_mm * footprint).powi(2) * 0.25) as usize;
    let peaks = peaks(&hist, least, cfg.colours.len());
    if peaks.len() < cfg.colours.len() {
        let seen: Vec<String> = peaks.iter().map(|p| format!("{}", p.0)).collect();
        return Err(VisionError::Unseen(format!(
            "fitting the colours needs a block of each of the palette's {} colours ({}) on the \
             board, clear of the arm: the camera sees {} paint(s), at hue(s) [{}]",
            cfg.colours.len(),
            cfg.colours
                .iter()
                .map(|c| c.colour.name())
                .collect::<Vec<_>>()
                .join(", "),
            peaks.len(),
            seen.join(", ")
        )));
    }
    let order = assign(&peaks, &cfg.colours);
    let n = order.len();
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let (prev, here, next) = (order[(k + n - 1) % n], order[k], order[(k + 1) % n]);
        let c = &cfg.colours[here.1];
        let centre = centroid(&hist, peaks[here.0].0);
        let peak = centre.round() as usize % BINS;
        let half = (c.hue[1] - c.hue[0]).rem_euclid(BINS as f64) / 2.0;
        // How far the window may reach down and up from the peak (bins): half its width, and
        // no farther than the valley toward each neighbour.
        let down = (peak + BINS - valley(&hist, peaks[prev.0].0, peak) - 1) % BINS;
        let up = (valley(&hist, peak, peaks[next.0].0) + BINS - peak) % BINS;
        let hue = [
            (peak as f64 - half.min(down as f64))
                .rem_euclid(BINS as f64)
                .round(),
            (peak as f64 + half.min(up as f64))
                .rem_euclid(BINS as f64)
                .round(),
        ];
        out.push(FittedColour {
            window: ColourRange { hue, ..c.clone() },
            peak: centre,
            pixels: peaks[here.0].1,
            was: c.hue,
        });
    }
    out.sort_by_key(|f| f.window.colour);
    Ok(out)
}

/// `hist` smoothed over ±[`SMOOTH`] bins around the circle.
fn smoothed(hist: &[usize; BINS]) -> [usize; BINS] {
    let mut out = [0usize; BINS];
    for (b, o) in out.iter_mut().enumerate() {
        *o = (0..=2 * SMOOTH)
            .map(|d| hist[(b + BINS + d - SMOOTH) % BINS])
            .sum();
    }
    out
}

/// The `most` strongest peaks of the smoothed histogram (bin, pixels within ±[`PEAK_APART`]
/// / 2 of it), each at least [`PEAK_APART`] from a stronger one and holding `least` pixels, in
/// hue order.
fn peaks(hist: &[usize; BINS], least: usize, most: usize) -> Vec<(usize, usize)> {
    let smooth = smoothed(hist);
    let mut bins: Vec<usize> = (0..BINS).filter(|&b| smooth[b] > 0).collect();
    bins.sort_by_key(|&b| std::cmp::Reverse(smooth[b]));
    let mut out: Vec<(usize, usize)> = Vec::new();
    for b in bins {
        if out.len() == most {
            break;
        }
        if out.iter().any(|&(p, _)| circular(p, b) < PEAK_APART) {
            continue;
        }
        let mass: usize = (0..=PEAK_APART)
            .map(|d| hist[(b + BINS + d - PEAK_APART / 2) % BINS])
            .sum();
        if mass >= least {
            out.push((b, mass));
        }
    }
    out.sort_by_key(|p| p.0);
    out
}

/// The mean hue of `hist` within ±[`PEAK_APART`] / 2 of bin `b` (around the circle).
fn centroid(hist: &[usize; BINS], b: usize) -> f64 {
    let r = PEAK_APART / 2;
    let (sum, n) = (0..=2 * r).fold((0.0, 0usize), |(s, n), d| {
        let k = hist[(b + BINS + d - r) % BINS];
        (s + k as f64 * (d as f64 - r as f64), n + k)
    });
    (b as f64 + sum / n.max(1) as f64).rem_euclid(BINS as f64)
}

/// Bins apart on the hue circle.
fn circular(a: usize, b: usize) -> usize {
    let d = a.abs_diff(b) % BINS;
    d.min(BINS - d)
}

/// Each peak (index into `peaks`, in hue order) with the colour (index into `colours`) it is:
/// the turn of the colours' order around the circle that puts every peak nearest its colour's
/// window centre. Returned in hue order of the peaks.
fn assign(peaks: &[(usize, usize)], colours: &[ColourRange]) -> Vec<(usize, usize)> {
    let centre = |c: &ColourRange| {
        let [a, b] = c.hue;
        let span = (b - a).rem_euclid(BINS as f64);
        ((a + span / 2.0).rem_euclid(BINS as f64)).round() as usize % BINS
    };
    let mut by_hue: Vec<(usize, usize)> = colours
        .iter()
        .enumerate()
        .map(|(k, c)| (centre(c), k))
        .collect();
    by_hue.sort_by_key(|c| c.0);
    let n = by_hue.len();
    let cost = |turn: usize| -> usize {
        (0..n)
            .map(|k| circular(peaks[k].0, by_hue[(k + turn) % n].0))
            .sum()
    };
    let turn = (0..n).min_by_key(|&t| cost(t)).unwrap_or(0);
    (0..n).map(|k| (k, by_hue[(k + turn) % n].1)).collect()
}

/// The emptiest bin of `hist` going up the circle from peak `a` to peak `b` (the middle of
/// the emptiest bins, so that an empty stretch is split evenly).
fn valley(hist: &[usize; BINS], a: usize, b: usize) -> usize {
    let span = (b + BINS - a) % BINS;
    let along: Vec<usize> = (1..span.max(1)).map(|d| (a + d) % BINS).collect();
    let Some(least) = along.iter().map(|&b| hist[b]).min() else {
        return (a + span / 2) % BINS;
    };
    let lows: Vec<usize> = along.into_iter().filter(|&b| hist[b] == least).collect();
    lows[lows.len() / 2]
}

/// One colour's window as `data/colours.json` keeps it.
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedColour {
    colour: String,
    hue: [f64; 2],
    peak: f64,
    pixels: usize,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Saved {
    colours: Vec<SavedColour>,
}

/// Writes the fitted windows to `path` (atomically, stamped with where they come from).
pub fn save(
    path: &std::path::Path,
    fitted: &[FittedColour],
    stamp: &crate::provenance::Stamp,
) -> Result<(), VisionError> {
    let saved = Saved {
        colours: fitted
            .iter()
            .map(|f| SavedColour {
                colour: f.window.colour.name().to_string(),
                hue: f.window.hue,
                peak: f.peak,
                pixels: f.pixels,
            })
            .collect(),
    };
    let text = stamp
        .json_text(&saved)
        .map_err(|e| VisionError::File(e.to_string()))?;
    crate::fsutil::write_atomic(path, text.as_bytes())
        .map_err(|e| VisionError::File(format!("cannot save {}: {e}", path.display())))
}

/// `cfg` with the windows saved at `path` (`Ok(None)` if there is no such file), each checked:
/// a colour of the palette, hues 0–180.
pub fn load(path: &std::path::Path, cfg: &BlockVision) -> Result<Option<BlockVision>, VisionError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(VisionError::File(format!("{}: {e}", path.display()))),
    };
    let bad = |why: String| {
        VisionError::File(format!(
            "{}: {why}: fit the colours again (calib.colours()) or delete the file",
            path.display()
        ))
    };
    let saved: Saved = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let mut out = cfg.clone();
    for c in &saved.colours {
        let colour = Colour::parse(&c.colour).map_err(|e| bad(e.0))?;
        if c.hue.iter().any(|h| !(0.0..=180.0).contains(h)) {
            return Err(bad(format!(
                "{}'s hue {:?}: hues are 0–180",
                c.colour, c.hue
            )));
        }
        let Some(w) = out.colours.iter_mut().find(|w| w.colour == colour) else {
            return Err(bad(format!(
                "{} is no colour of the workcell's palette",
                c.colour
            )));
        };
        w.hue = c.hue;
    }
    Ok(Some(out))
}

/// The fitted windows as the colours of `cfg`.
pub fn with_fitted(cfg: &BlockVision, fitted: &[FittedColour]) -> BlockVision {
    let mut out = cfg.clone();
    for c in &mut out.colours {
        if let Some(f) = fitted.iter().find(|f| f.window.colour == c.colour) {
            *c = f.window.clone();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn window(colour: Colour, hue: [f64; 2]) -> ColourRange {
        ColourRange {
            colour,
            hue,
            s_min: 90.0,
            v_min: 40.0,
            white_min: 0.0,
        }
    }

    fn palette() -> Vec<ColourRange> {
        vec![
            window(Colour::Red, [168.0, 6.0]),
            window(Colour::Orange, [7.0, 19.0]),
            window(Colour::Yellow, [20.0, 38.0]),
            window(Colour::Green, [45.0, 90.0]),
            window(Colour::Blue, [95.0, 125.0]),
            window(Colour::Purple, [126.0, 167.0]),
        ]
    }

    #[test]
    fn peaks_moved_by_a_warm_light_are_each_their_colour_with_borders_between_them() {
        // Under a warm light: red at 1, orange at 12, yellow at 18 (in orange's window), green
        // 60, blue 112, purple 170 (in red's).
        let mut hist = [0usize; BINS];
        for (peak, n) in [
            (1, 900),
            (12, 800),
            (18, 700),
            (60, 900),
            (112, 900),
            (170, 600),
        ] {
            for d in 0..5 {
                hist[(peak + BINS + d - 2) % BINS] += n / 5;
            }
        }
        let found = peaks(&hist, 100, 6);
        assert_eq!(
            found.iter().map(|p| p.0).collect::<Vec<_>>(),
            vec![1, 12, 18, 60, 112, 170]
        );
        let order = assign(&found, &palette());
        let names: Vec<Colour> = order.iter().map(|&(_, c)| palette()[c].colour).collect();
        assert_eq!(
            names,
            vec![
                Colour::Red,
                Colour::Orange,
                Colour::Yellow,
                Colour::Green,
                Colour::Blue,
                Colour::Purple
            ]
        );
        // Between orange (12) and yellow (18) the emptiest bin is the middle one.
        assert_eq!(valley(&hist, 12, 18), 15);
        // Between purple (170) and red (1), through 0: the middle of the empty run 173..178.
        assert_eq!(valley(&hist, 170, 1), 176);
        assert!((centroid(&hist, 18) - 18.0).abs() < 1e-9);
    }

    #[test]
    fn too_few_peaks_are_found_as_few() {
        let mut hist = [0usize; BINS];
        hist[30] = 500;
        hist[31] = 40;
        let found = peaks(&hist, 100, 6);
        assert_eq!(found.len(), 1);
        assert!(
            (centroid(&hist, found[0].0) - 30.07).abs() < 0.01,
            "{found:?}"
        );
        assert!(peaks(&[0; BINS], 1, 6).is_empty());
    }
}
