//! Curvature of the TBSS's six boundary surfaces, from its first and second derivatives.

use glam::DVec3;

use super::Tbss;

/// One of the six faces of the parameter cube: the axis held fixed (0 = u, 1 = v, 2 = w) and
/// its value (0 or 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    /// The fixed axis.
    pub axis: usize,
    /// True for the face at 1, false for the face at 0.
    pub high: bool,
}

impl Face {
    /// All six faces: u=0, u=1, v=0, v=1, w=0, w=1.
    pub const ALL: [Face; 6] = [
        Face {
            axis: 0,
            high: false,
        },
        Face {
            axis: 0,
            high: true,
        },
        Face {
            axis: 1,
            high: false,
        },
        Face {
            axis: 1,
            high: true,
        },
        Face {
            axis: 2,
            high: false,
        },
        Face {
            axis: 2,
            high: true,
        },
    ];

    /// The parameter point of the face at face coordinates (s, t), the two free parameters in
    /// increasing axis order.
    pub fn point(self, s: f64, t: f64) -> [f64; 3] {
        let fixed = if self.high { 1.0 } else { 0.0 };
        match self.axis {
            0 => [fixed, s, t],
            1 => [s, fixed, t],
            _ => [s, t, fixed],
        }
    }
}

/// Which curvature of a boundary surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
#[non_exhaustive]
pub enum CurvatureKind {
    /// Mean curvature H = (k1 + k2) / 2, positive where the surface bends away from the outward
    /// normal (convex parts of the solid).
    Mean,
    /// Gaussian curvature K = k1 * k2.
    Gauss,
}

impl Tbss {
    /// The mean or Gaussian curvature of the boundary surface `face` at face coordinates (s, t).
    /// The normal is the solid's outward normal, so a convex part (a ball) has H > 0.
    /// Returns 0 where the surface is singular (|S_s x S_t| = 0).
    pub fn boundary_curvature(&self, face: Face, s: f64, t: f64, kind: CurvatureKind) -> f64 {
        let [u, v, w] = face.point(s, t);
        let d = self.volume().derivatives(u, v, w, 2).d;
        let at = |o: [usize; 3]| d[o[0]][o[1]][o[2]];
        let o = FaceOrders::new(face);
        curvature(
            face,
            at(o.s),
            at(o.t),
            at(o.ss),
            at(o.st),
            at(o.tt),
            at(o.n),
            kind,
        )
    }

    /// The curvature of boundary surface `face` on the tensor grid `s x t` of its free
    /// parameters (t fastest), by separable grid evaluation of the derivatives.
    pub fn boundary_curvature_grid(
        &self,
        face: Face,
        s: &[f64],
        t: &[f64],
        kind: CurvatureKind,
    ) -> Vec<f64> {
        let fixed = [if face.high { 1.0 } else { 0.0 }];
        let o = FaceOrders::new(face);
        let grid = |orders: [usize; 3]| -> Vec<DVec3> {
            match face.axis {
                0 => self.volume().eval_grid(&fixed, s, t, orders),
                1 => {
                    // (s, fixed, t): the grid's order is s, then t.
                    self.volume().eval_grid(s, &fixed, t, orders)
                }
                _ => self.volume().eval_grid(s, t, &fixed, orders),
            }
        };
        let (gs, gt, gss, gst, gtt, gn) = (
            grid(o.s),
            grid(o.t),
            grid(o.ss),
            grid(o.st),
            grid(o.tt),
            grid(o.n),
        );
        (0..gs.len())
            .map(|i| curvature(face, gs[i], gt[i], gss[i], gst[i], gtt[i], gn[i], kind))
            .collect()
    }
}

/// Derivative orders of the face's parametrization (s, t, second derivatives) and of the
/// direction across it.
struct FaceOrders {
    s: [usize; 3],
    t: [usize; 3],
    ss: [usize; 3],
    st: [usize; 3],
    tt: [usize; 3],
    n: [usize; 3],
}

impl FaceOrders {
    fn new(face: Face) -> Self {
        let (a, b) = match face.axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let unit = |x: usize| {
            let mut o = [0; 3];
            o[x] = 1;
            o
        };
        let two = |x: usize, y: usize| {
            let mut o = [0; 3];
            o[x] += 1;
            o[y] += 1;
            o
        };
        FaceOrders {
            s: unit(a),
            t: unit(b),
            ss: two(a, a),
            st: two(a, b),
            tt: two(b, b),
            n: unit(face.axis),
        }
    }
}

/// Mean or Gaussian curvature from the surface derivatives and the cross derivative (which
/// tells which side is inside).
#[allow(clippy::too_many_arguments)]
fn curvature(
    face: Face,
    ss: DVec3,
    st: DVec3,
    sss: DVec3,
    sst: DVec3,
    stt: DVec3,
    across: DVec3,
    kind: CurvatureKind,
) -> f64 {
    let cross = ss.cross(st);
    let len = cross.length();
    if len < 1e-300 {
        return 0.0;
    }
    let mut n = cross / len;
    // Outward: dP/d(axis) points inward on the low face and outward on the high face.
    if n.dot(across) * if face.high { -1.0 } else { 1.0 } > 0.0 {
        n = -n;
    }
    let (e, f, g) = (ss.dot(ss), ss.dot(st), st.dot(st));
    // Second fundamental form with the inward normal, so that convex gives H > 0.
    let (l, m, nn) = (-sss.dot(n), -sst.dot(n), -stt.dot(n));
    let den = e * g - f * f;
    if den <= 0.0 {
        return 0.0;
    }
    match kind {
        CurvatureKind::Gauss => (l * nn - m * m) / den,
        CurvatureKind::Mean => (e * nn - 2.0 * f * m + g * l) / (2.0 * den),
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use crate::tbss::builtin;

    #[test]
    fn tube_faces_have_cylinder_curvature() {
        // Sector of radii 10..20: the outer face (u=1) is a cylinder of radius 20, convex
        // (H = 1/40, K = 0); the inner face (u=0) is concave (H = -1/20).
        let t = builtin("tube").unwrap();
        let outer = t.boundary_curvature(
            Face {
                axis: 0,
                high: true,
            },
            0.4,
            0.5,
            CurvatureKind::Mean,
        );
        let inner = t.boundary_curvature(
            Face {
                axis: 0,
                high: false,
            },
            0.4,
            0.5,
            CurvatureKind::Mean,
        );
        let k = t.boundary_curvature(
            Face {
                axis: 0,
                high: true,
            },
            0.4,
            0.5,
            CurvatureKind::Gauss,
        );
        assert!((outer - 1.0 / 40.0).abs() < 1e-4, "{outer}");
        assert!((inner + 1.0 / 20.0).abs() < 1e-4, "{inner}");
        assert!(k.abs() < 1e-6, "{k}");
        // Flat end faces.
        let h = t.boundary_curvature(
            Face {
                axis: 2,
                high: false,
            },
            0.3,
            0.3,
            CurvatureKind::Mean,
        );
        assert!(h.abs() < 1e-9);
    }
}
