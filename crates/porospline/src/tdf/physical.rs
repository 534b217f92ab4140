//! Porosity in the part, not in the parameter cube: the TBSS stretches cells unevenly, so a
//! threshold that gives porosity P in every unit cell of the cube gives another porosity in the
//! part, where each point weighs |det J|. This corrects a porosity-target TDF region by region
//! until the |det J|-weighted porosity of each region matches the target there.
//!
//! The part is sampled on a grid (|det J| and the target at the midpoints, psi at a fixed
//! random point of each grid cell, so that the samples do not alias with the cells),
//! the parameter cube is cut into a grid of regions of about two cells a side, and each round
//! finds for every region the threshold offset that gives its target exactly on its samples (a
//! weighted quantile of psi - C), spreads the offsets trilinearly over the TDF's grid, and fits
//! again. The authors' two porosity-preservation routines (SPEC-authors.md) scale thresholds by
//! a global factor and ignore det J; this matches each region's physical volume.

use std::time::Instant;

use serde::Serialize;

use super::{Result, TdfBuild, TdfError, TdfSpec, Threshold};
use crate::bspline::GridData;
use crate::expr::Expr;
use crate::tbss::Tbss;
use crate::tpms::{PeriodCoefficients, Structure, TpmsKind};

/// At most this many samples of the part (8 million: about 160 MB while correcting).
pub const MAX_SAMPLES: f64 = 8e6;

/// Samples per unit cell along each axis, before the cap.
pub const SAMPLES_PER_CELL: usize = 12;

/// Correction rounds at most.
pub const MAX_ROUNDS: usize = 8;

/// A round stops the correction when every region is this close to its target.
pub const REGION_TOLERANCE: f64 = 0.002;

/// The porosity of each region of the part against its target, before and after correction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionPorosity {
    /// Regions along u, v, w (equal parameter intervals).
    pub regions: [usize; 3],
    /// Samples along u, v, w.
    pub samples: [usize; 3],
    /// Per region (u slowest, w fastest): the |det J|-weighted mean of the target.
    pub target: Vec<f64>,
    /// Per region: the physical porosity of the uncorrected TDF (the cube's porosity).
    pub before: Vec<f64>,
    /// Per region: the physical porosity of the corrected TDF.
    pub after: Vec<f64>,
    /// Largest |achieved - target| over the regions, before correction.
    pub max_error_before: f64,
    /// Largest |achieved - target| over the regions, after correction.
    pub max_error_after: f64,
    /// The porosity of the whole part, before and after.
    pub whole_before: f64,
    /// After correction.
    pub whole_after: f64,
    /// Rounds of correction.
    pub rounds: usize,
    /// Seconds.
    pub seconds: f64,
}

/// The regions of a design of `periods` cells: about two cells a side, 1 to 8 per axis.
pub fn regions_for(periods: PeriodCoefficients) -> [usize; 3] {
    periods.0.map(|c| ((c / 2.0).floor() as usize).clamp(1, 8))
}

/// The part sampled on a grid: det J and the target at the midpoints, psi at a point jittered
/// in each grid cell.
struct Samples {
    n: [usize; 3],
    regions: [usize; 3],
    /// |det J| per sample (u slowest, w fastest).
    weight: Vec<f64>,
    psi: Vec<f64>,
    target: Vec<f64>,
    region: Vec<u32>,
    params: [Vec<f64>; 3],
}

impl Samples {
    fn new(
        tbss: &Tbss,
        tpms: TpmsKind,
        periods: PeriodCoefficients,
        target: &Expr,
        regions: [usize; 3],
    ) -> Samples {
        use rayon::prelude::*;
        let cells: f64 = periods.0.iter().product();
        let per_cell = (SAMPLES_PER_CELL as f64)
            .min((MAX_SAMPLES / cells.max(1.0)).cbrt())
            .max(4.0);
        let n = periods.0.map(|c| ((c * per_cell).ceil() as usize).max(2));
        let params = n.map(|m| {
            (0..m)
                .map(|i| (i as f64 + 0.5) / m as f64)
                .collect::<Vec<_>>()
        });
        let weight: Vec<f64> = tbss
            .det_j_grid(&params[0], &params[1], &params[2])
            .into_iter()
            .map(f64::abs)
            .collect();
        let region_of = |a: usize, t: f64| ((t * regions[a] as f64) as usize).min(regions[a] - 1);
        let plane = n[1] * n[2];
        let mut psi = vec![0.0; n[0] * plane];
        let mut tgt = vec![0.0; n[0] * plane];
        let mut region = vec![0u32; n[0] * plane];
        psi.par_chunks_mut(plane)
            .zip(tgt.par_chunks_mut(plane))
            .zip(region.par_chunks_mut(plane))
            .enumerate()
            .for_each(|(i, ((p, t), r))| {
                let ru = region_of(0, params[0][i]);
                for j in 0..n[1] {
                    let rv = region_of(1, params[1][j]);
                    for k in 0..n[2] {
                        let at = j * n[2] + k;
                        // psi at a point jittered within the sample's cell: a grid of midpoints
                        // aliases with the cells (balljoint: a region read 0.500 on the grid
                        // and 0.473 by random points), and a correction fitted to it keeps
                        // the aliasing error. det J and the threshold vary slowly: the
                        // midpoint's serve.
                        let index = ((i * n[1] + j) * n[2] + k) as u64;
                        let q = [i, j, k]
                            .iter()
                            .enumerate()
                            .map(|(a, &x)| {
                                let r = unit_random(index.wrapping_mul(3).wrapping_add(a as u64));
                                std::f64::consts::TAU * periods.0[a] * (x as f64 + r) / n[a] as f64
                            })
                            .collect::<Vec<_>>();
                        p[at] = tpms.psi(q[0], q[1], q[2]);
                        t[at] = target.eval(&[params[0][i], params[1][j], params[2][k]]);
                        let rw = region_of(2, params[2][k]);
                        r[at] = ((ru * regions[1] + rv) * regions[2] + rw) as u32;
                    }
                }
            });
        Samples {
            n,
            regions,
            weight,
            psi,
            target: tgt,
            region,
            params,
        }
    }

    fn region_count(&self) -> usize {
        self.regions.iter().product()
    }

    /// The threshold at every sample.
    fn thresholds(&self, t: &Threshold) -> Vec<f64> {
        use rayon::prelude::*;
        let plane = self.n[1] * self.n[2];
        let sampler = t.plane_sampler(&self.params[1], &self.params[2]);
        let mut c = vec![0.0; self.n[0] * plane];
        c.par_chunks_mut(plane)
            .enumerate()
            .for_each(|(i, out)| sampler.plane(self.params[0][i], out));
        c
    }

    /// Per region, the |det J|-weighted mean of the target.
    fn region_targets(&self) -> Vec<f64> {
        let mut sum = vec![(0.0, 0.0); self.region_count()];
        for ((&w, &t), &r) in self.weight.iter().zip(&self.target).zip(&self.region) {
            sum[r as usize].0 += w * t;
            sum[r as usize].1 += w;
        }
        sum.iter()
            .map(|&(a, b)| if b > 0.0 { a / b } else { 0.0 })
            .collect()
    }

    /// Per region and for the whole part, the physical porosity where the corrected field is
    /// `c` at the samples.
    fn porosity(&self, field: Corrected, c: &[f64]) -> (Vec<f64>, f64) {
        let mut sum = vec![(0.0, 0.0); self.region_count()];
        let (mut all, mut pore) = (0.0, 0.0);
        for (i, &r) in self.region.iter().enumerate() {
            let w = self.weight[i];
            let p = if field.is_solid(self.psi[i], c[i]) {
                0.0
            } else {
                w
            };
            sum[r as usize].0 += p;
            sum[r as usize].1 += w;
            all += w;
            pore += p;
        }
        (
            sum.iter()
                .map(|&(a, b)| if b > 0.0 { a / b } else { 0.0 })
                .collect(),
            if all > 0.0 { pore / all } else { 0.0 },
        )
    }

    /// Per region, the field's offset that gives the region its target on its samples: a
    /// weighted quantile of the key (psi - C for a threshold).
    fn offsets(&self, field: Corrected, c: &[f64], targets: &[f64]) -> Vec<f64> {
        use rayon::prelude::*;
        let mut by_region: Vec<Vec<(f64, f64)>> = vec![Vec::new(); self.region_count()];
        for (i, &r) in self.region.iter().enumerate() {
            by_region[r as usize].push((field.key(self.psi[i], c[i]), self.weight[i]));
        }
        by_region
            .par_iter_mut()
            .zip(targets.par_iter())
            .map(|(s, &target)| {
                if s.is_empty() {
                    return 0.0;
                }
                s.sort_by(|a, b| a.0.total_cmp(&b.0));
                let total: f64 = s.iter().map(|x| x.1).sum();
                // Pore: pores where psi - C < delta, so the weight below delta is the target.
                // Rod (and a centred sheet): pores where the key is above delta, so the
                // weight below is 1 - target.
                let below = if field.pores_above() {
                    1.0 - target
                } else {
                    target
                } * total;
                let mut acc = 0.0;
                for (a, &(k, w)) in s.iter().enumerate() {
                    if acc + w >= below {
                        // Between this sample's key and the previous one's.
                        let prev = if a > 0 { s[a - 1].0 } else { k };
                        return 0.5 * (prev + k);
                    }
                    acc += w;
                }
                s[s.len() - 1].0
            })
            .collect()
    }
}

/// What the corrected field is: the threshold C of a pore or rod, or the thickness t of a
/// sheet centred at c0 (solid where |psi - c0| <= t/2, which is a rod in |psi - c0| with
/// threshold t/2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Corrected {
    /// The threshold of a pore or rod structure.
    Threshold(Structure),
    /// The thickness of a sheet centred at `centre`.
    CentredSheet {
        /// c0.
        centre: f64,
    },
}

impl Corrected {
    /// Whether a sample of psi is solid where the field's value is `x`.
    #[inline]
    fn is_solid(self, psi: f64, x: f64) -> bool {
        match self {
            Corrected::Threshold(s) => s.is_solid(psi - x),
            Corrected::CentredSheet { centre } => (psi - centre).abs() <= 0.5 * x,
        }
    }

    /// The key whose weighted quantile gives the offset, and the offset's scale on the field:
    /// pores lie below the key's offset (pore) or above it (rod, sheet).
    #[inline]
    fn key(self, psi: f64, x: f64) -> f64 {
        match self {
            Corrected::Threshold(_) => psi - x,
            Corrected::CentredSheet { centre } => (psi - centre).abs() - 0.5 * x,
        }
    }

    /// True when the pores are where the key is above the offset.
    fn pores_above(self) -> bool {
        !matches!(self, Corrected::Threshold(Structure::Pore))
    }

    /// The change of the field for an offset `d` of the key.
    fn step(self, d: f64) -> f64 {
        match self {
            Corrected::Threshold(_) => d,
            Corrected::CentredSheet { .. } => 2.0 * d,
        }
    }
}

/// A number in [0, 1) from `x` (splitmix64): the samples' fixed jitter.
fn unit_random(x: u64) -> f64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// The trilinear interpolation at (u, v, w) of per-region values at the regions' centres
/// (held constant beyond the outer centres).
fn interpolate(values: &[f64], regions: [usize; 3], uvw: [f64; 3]) -> f64 {
    let mut lo = [0usize; 3];
    let mut f = [0.0; 3];
    for a in 0..3 {
        let x = (uvw[a] * regions[a] as f64 - 0.5).clamp(0.0, (regions[a] - 1) as f64);
        lo[a] = (x.floor() as usize).min(regions[a].saturating_sub(2));
        f[a] = if regions[a] > 1 {
            x - lo[a] as f64
        } else {
            0.0
        };
    }
    let idx = |i: usize, j: usize, k: usize| (i * regions[1] + j) * regions[2] + k;
    let mut sum = 0.0;
    for di in 0..2 {
        for dj in 0..2 {
            for dk in 0..2 {
                let (i, j, k) = (lo[0] + di, lo[1] + dj, lo[2] + dk);
                if i >= regions[0] || j >= regions[1] || k >= regions[2] {
                    continue;
                }
                let w = [di, dj, dk]
                    .iter()
                    .zip(&f)
                    .map(|(&d, &t)| if d == 1 { t } else { 1.0 - t })
                    .product::<f64>();
                sum += w * values[idx(i, j, k)];
            }
        }
    }
    sum
}

/// Builds the porosity-target TDF `spec` (its method a porosity expression) and corrects it
/// so that each region of the part has the target's porosity by physical volume. Sheets are
/// refused here: their thickness is corrected instead ([`super::build_sheet`]).
pub fn build_physical(
    spec: &TdfSpec,
    target: &str,
    tbss: &Tbss,
    tpms: TpmsKind,
    structure: Structure,
    periods: PeriodCoefficients,
) -> Result<(TdfBuild, RegionPorosity)> {
    let start = Instant::now();
    if let Structure::Sheet { .. } = structure {
        return Err(TdfError::value(
            "porosity_space",
            "a sheet's porosity in the part is held by its thickness: build it with build_sheet",
        ));
    }
    let (grid, _) = spec.grid_values(tbss, tpms, structure)?;
    let valid = tpms.valid_range(structure);
    let (mut build, regions) = correct(
        spec,
        target,
        grid,
        valid,
        Corrected::Threshold(structure),
        (tbss, tpms, periods),
        start,
    )?;
    build.report.method = "porosity (physical)".into();
    Ok((build, regions))
}

/// Fits `grid` within `valid` and corrects it region by region (see the module docs) until
/// the |det J|-weighted porosity of each region of the part matches `target`.
pub(super) fn correct(
    spec: &TdfSpec,
    target: &str,
    grid: GridData<f64>,
    valid: (f64, f64),
    field: Corrected,
    (tbss, tpms, periods): (&Tbss, TpmsKind, PeriodCoefficients),
    start: Instant,
) -> Result<(TdfBuild, RegionPorosity)> {
    let expr = Expr::parse(target, &["u", "v", "w"]).map_err(TdfError::expr("porosity"))?;
    let fit = |values: Vec<f64>| -> Result<TdfBuild> {
        spec.fit_grid(
            GridData {
                params: grid.params.clone(),
                values,
            },
            None,
            None,
            Some(valid),
            start,
        )
    };
    let mut build = fit(grid.values.clone())?;
    let regions = regions_for(periods);
    let samples = Samples::new(tbss, tpms, periods, &expr, regions);
    let targets = samples.region_targets();
    let c = samples.thresholds(&Threshold::Spline(build.spline.clone()));
    let (before, whole_before) = samples.porosity(field, &c);
    let error = |p: &[f64]| {
        p.iter()
            .zip(&targets)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let max_error_before = error(&before);
    let (mut after, mut whole_after) = (before.clone(), whole_before);
    let mut delta = vec![0.0; targets.len()];
    let mut rounds = 0;
    let mut c = c;
    while rounds < MAX_ROUNDS && error(&after) > REGION_TOLERANCE {
        rounds += 1;
        let d = samples.offsets(field, &c, &targets);
        for (t, x) in delta.iter_mut().zip(&d) {
            *t += field.step(*x);
        }
        let [na, nb, nc] = grid.dims();
        let mut values = grid.values.clone();
        for a in 0..na {
            for b in 0..nb {
                for k in 0..nc {
                    let uvw = [grid.params[0][a], grid.params[1][b], grid.params[2][k]];
                    let v = &mut values[(a * nb + b) * nc + k];
                    *v = (*v + interpolate(&delta, regions, uvw)).clamp(valid.0, valid.1);
                }
            }
        }
        let next = fit(values)?;
        c = samples.thresholds(&Threshold::Spline(next.spline.clone()));
        let (p, whole) = samples.porosity(field, &c);
        if error(&p) >= error(&after) {
            // The fit's smoothing undid the round: keep the better spline.
            break;
        }
        build = next;
        after = p;
        whole_after = whole;
    }
    build.report.seconds = start.elapsed().as_secs_f64();
    Ok((
        build,
        RegionPorosity {
            regions,
            samples: samples.n,
            max_error_before,
            max_error_after: error(&after),
            target: targets,
            before,
            after,
            whole_before,
            whole_after,
            rounds,
            seconds: start.elapsed().as_secs_f64(),
        },
    ))
}
