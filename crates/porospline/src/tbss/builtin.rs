//! Built-in solids: real TBSSs with positive det J everywhere, each with a line of description.
//!
//! Names take optional comma-separated parameters after a colon, e.g. `box:20,10,5` or
//! `tube:10,20,10,180`. Sizes are in millimetres.

use glam::DVec3;

use super::{Result, Tbss, TbssError};
use crate::bspline::{least_squares, GridData, KnotVector};

/// A built-in solid's name, parameters and description.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltinInfo {
    /// The name to pass as a SOURCE.
    pub name: &'static str,
    /// The optional parameters and their defaults.
    pub parameters: &'static str,
    /// One line on what it is.
    pub description: &'static str,
}

const BUILTINS: &[BuiltinInfo] = &[
    BuiltinInfo {
        name: "unit-cube",
        parameters: "",
        description: "the identity map of the unit cube (trilinear); det J = 1",
    },
    BuiltinInfo {
        name: "box",
        parameters: "LX,LY,LZ (default 20,10,10)",
        description: "an axis-aligned box LX x LY x LZ (trilinear); det J = LX*LY*LZ",
    },
    BuiltinInfo {
        name: "bent-beam",
        parameters: "L,W,H,RISE (default 40,10,10,10)",
        description: "an L x W x H beam bent into a parabolic arch of height RISE (quadratic in u, exact); det J = L*W*H, volume L*W*H",
    },
    BuiltinInfo {
        name: "tube",
        parameters: "R0,R1,H,DEGREES (default 10,20,10,180)",
        description: "an annular sector: radii R0..R1 along u, sweep DEGREES along v, height H along w; the circle is a cubic B-spline with 16 control points fitted by least squares (radial error about 5e-6 of the radius at 180 degrees)",
    },
    BuiltinInfo {
        name: "ball",
        parameters: "R (default 10)",
        description: "a ball of radius R: the elliptical cube-to-ball map, as a tricubic B-spline with 16^3 control points at the Greville points (variation diminishing); surface within 0.5% of R, volume 1.1% below 4/3 pi R^3",
    },
];

/// The built-in solids, in listing order.
pub fn builtin_names() -> &'static [BuiltinInfo] {
    BUILTINS
}

fn params(name: &str, text: Option<&str>, defaults: &[f64]) -> Result<Vec<f64>> {
    let bad = |reason: String| TbssError::BuiltinParameters {
        name: name.to_string(),
        reason,
    };
    let Some(text) = text else {
        return Ok(defaults.to_vec());
    };
    let values: Vec<f64> = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|_| bad(format!("'{s}' is not a number")))
        })
        .collect::<Result<_>>()?;
    if values.len() != defaults.len() {
        return Err(bad(format!(
            "expected {} values, found {}",
            defaults.len(),
            values.len()
        )));
    }
    if let Some(v) = values.iter().find(|v| !v.is_finite() || **v <= 0.0) {
        return Err(bad(format!("{v} is not a positive number")));
    }
    Ok(values)
}

/// Builds the built-in solid `spec` (`name` or `name:p1,p2,...`).
pub fn builtin(spec: &str) -> Result<Tbss> {
    let (name, args) = match spec.split_once(':') {
        Some((n, a)) => (n, Some(a)),
        None => (spec, None),
    };
    match name {
        "unit-cube" => {
            if args.is_some() {
                return Err(TbssError::BuiltinParameters {
                    name: name.into(),
                    reason: "takes no parameters".into(),
                });
            }
            boxed(1.0, 1.0, 1.0)
        }
        "box" => {
            let p = params(name, args, &[20.0, 10.0, 10.0])?;
            boxed(p[0], p[1], p[2])
        }
        "bent-beam" => {
            let p = params(name, args, &[40.0, 10.0, 10.0, 10.0])?;
            bent_beam(p[0], p[1], p[2], p[3])
        }
        "tube" => {
            let p = params(name, args, &[10.0, 20.0, 10.0, 180.0])?;
            if p[1] <= p[0] || p[3] > 359.0 {
                return Err(TbssError::BuiltinParameters {
                    name: name.into(),
                    reason: "needs R0 < R1 and DEGREES <= 359".into(),
                });
            }
            tube(p[0], p[1], p[2], p[3])
        }
        "ball" => {
            let p = params(name, args, &[10.0])?;
            ball(p[0])
        }
        _ => Err(TbssError::UnknownBuiltin(spec.to_string())),
    }
}

fn linear() -> KnotVector {
    KnotVector::clamped_uniform(1, 2).expect("valid linear knots")
}

fn boxed(lx: f64, ly: f64, lz: f64) -> Result<Tbss> {
    box_solid(DVec3::ZERO, DVec3::new(lx, ly, lz))
}

/// The axis-aligned box from `lo` with sides `size` as a trilinear TBSS:
/// x = lo + size * (u, v, w).
pub fn box_solid(lo: DVec3, size: DVec3) -> Result<Tbss> {
    let mut c = Vec::with_capacity(8);
    for i in 0..2 {
        for j in 0..2 {
            for k in 0..2 {
                c.push(lo + size * DVec3::new(i as f64, j as f64, k as f64));
            }
        }
    }
    Tbss::from_parts([linear(), linear(), linear()], c)
}

fn bent_beam(l: f64, w: f64, h: f64, rise: f64) -> Result<Tbss> {
    // Quadratic Bezier in u: z offset 4 u (1-u) RISE has control values 0, 2 RISE, 0.
    let bu = KnotVector::clamped_uniform(2, 3)?;
    let mut c = Vec::with_capacity(12);
    for (i, off) in [0.0, 2.0 * rise, 0.0].iter().enumerate() {
        for j in 0..2 {
            for k in 0..2 {
                c.push(DVec3::new(
                    l * i as f64 / 2.0,
                    w * j as f64,
                    h * k as f64 + off,
                ));
            }
        }
    }
    Tbss::from_parts([bu, linear(), linear()], c)
}

/// Fits `map` (from the unit cube) by least squares on a tensor grid of `m` points per axis.
fn fit(
    bases: [KnotVector; 3],
    m: [usize; 3],
    map: impl Fn(f64, f64, f64) -> DVec3,
) -> Result<Tbss> {
    let g = |n: usize| super::unit_grid(n);
    let params = [g(m[0]), g(m[1]), g(m[2])];
    let mut values = Vec::with_capacity(m[0] * m[1] * m[2]);
    for &u in &params[0] {
        for &v in &params[1] {
            for &w in &params[2] {
                values.push(map(u, v, w));
            }
        }
    }
    let (vol, _) = least_squares(bases, &GridData { params, values })?;
    Tbss::new(vol)
}

/// Control points of the tube's circular arc.
const TUBE_ARC_POINTS: usize = 16;

fn tube(r0: f64, r1: f64, h: f64, degrees: f64) -> Result<Tbss> {
    let sweep = degrees.to_radians();
    // u: radius, v: angle, w: height (this order is right-handed).
    let bv = KnotVector::clamped_uniform(3, TUBE_ARC_POINTS)?;
    fit(
        [linear(), bv, linear()],
        [2, 6 * TUBE_ARC_POINTS, 2],
        |u, v, w| {
            let r = r0 + (r1 - r0) * u;
            let a = sweep * v;
            DVec3::new(r * a.cos(), r * a.sin(), h * w)
        },
    )
}

/// The 3D elliptical grid mapping of the cube [-1,1]^3 onto the unit ball, scaled by `r`,
/// at parameters (u, v, w) of the unit cube. Smooth, but singular (det J = 0) on the cube's edges.
pub fn ball_map(r: f64, u: f64, v: f64, w: f64) -> DVec3 {
    let a = DVec3::new(2.0 * u - 1.0, 2.0 * v - 1.0, 2.0 * w - 1.0);
    let s = a * a;
    let f = |p: f64, q: f64| (1.0 - p / 2.0 - q / 2.0 + p * q / 3.0).max(0.0).sqrt();
    DVec3::new(a.x * f(s.y, s.z), a.y * f(s.z, s.x), a.z * f(s.x, s.y)) * r
}

/// Control points per axis of the ball.
const BALL_POINTS: usize = 16;

fn ball(r: f64) -> Result<Tbss> {
    // Schoenberg's variation-diminishing spline: control points are the exact map at the
    // Greville abscissae. Unlike a least-squares fit it does not oscillate, so det J stays
    // positive (the spline rounds off the map's singular edges).
    let b = KnotVector::clamped_uniform(3, BALL_POINTS)?;
    let g = b.greville();
    let mut c = Vec::with_capacity(g.len().pow(3));
    for &u in &g {
        for &v in &g {
            for &w in &g {
                c.push(ball_map(r, u, v, w));
            }
        }
    }
    Tbss::from_parts([b.clone(), b.clone(), b], c)
}

#[cfg(test)]
mod test {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn every_builtin_is_right_handed_with_closed_form_volume() {
        let cases: &[(&str, f64, f64)] = &[
            ("unit-cube", 1.0, 1e-12),
            ("box:2,3,4", 24.0, 1e-12),
            ("bent-beam", 4000.0, 1e-9),
            ("tube", 0.5 * PI * (400.0 - 100.0) * 10.0, 1e-5),
            ("tube:1,2,3,90", 0.25 * PI * 3.0 * 3.0, 1e-5),
            ("ball", 4.0 / 3.0 * PI * 1000.0, 0.012),
        ];
        for &(name, exact, rel) in cases {
            let t = builtin(name).unwrap();
            let v = t.volume_report();
            eprintln!(
                "{name}: volume {} vs {exact}, det J min {}",
                v.signed,
                t.jacobian_report(41).min
            );
            assert!(
                ((v.signed - exact) / exact).abs() < rel,
                "{name}: {} vs {exact}",
                v.signed
            );
            let j = t.jacobian_report(41);
            assert!(j.min > 0.0, "{name}: det J min {}", j.min);
            assert_eq!(j.folded_fraction, 0.0, "{name}");
        }
    }

    #[test]
    fn tube_radial_error_is_as_stated() {
        let t = builtin("tube").unwrap();
        let mut worst = 0.0f64;
        for i in 0..=2000 {
            let v = i as f64 / 2000.0;
            for (u, r) in [(0.0, 10.0), (1.0, 20.0)] {
                let p = t.eval(u, v, 0.5);
                worst = worst.max(((p.x * p.x + p.y * p.y).sqrt() - r).abs() / r);
            }
        }
        eprintln!("tube radial error {worst:e}");
        assert!(worst < 1e-5, "radial error {worst}");
    }

    #[test]
    fn ball_surface_error_is_as_stated() {
        let t = builtin("ball").unwrap();
        let mut worst = 0.0f64;
        for i in 0..=60 {
            for j in 0..=60 {
                let (s, q) = (i as f64 / 60.0, j as f64 / 60.0);
                for p in [
                    [0.0, s, q],
                    [1.0, s, q],
                    [s, 0.0, q],
                    [s, 1.0, q],
                    [s, q, 0.0],
                    [s, q, 1.0],
                ] {
                    let x = t.eval(p[0], p[1], p[2]);
                    worst = worst.max((x.length() - 10.0).abs() / 10.0);
                }
            }
        }
        eprintln!("ball surface error {worst:e}");
        assert!(worst < 0.005, "surface error {worst}");
    }

    #[test]
    fn bad_parameters_are_rejected() {
        assert!(matches!(
            builtin("box:1,2"),
            Err(TbssError::BuiltinParameters { .. })
        ));
        assert!(matches!(
            builtin("box:1,x,2"),
            Err(TbssError::BuiltinParameters { .. })
        ));
        assert!(matches!(
            builtin("tube:2,1,1,90"),
            Err(TbssError::BuiltinParameters { .. })
        ));
        assert!(matches!(
            builtin("donut"),
            Err(TbssError::UnknownBuiltin(_))
        ));
    }
}
