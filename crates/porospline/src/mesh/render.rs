//! A small software rasterizer for previews: orthographic view, z-buffer, flat Lambert shading.
//! Front faces are grey-blue, back faces red, so an inverted or open mesh shows at a glance.

use glam::DVec3;

use super::Mesh;

/// An RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixels, RGB.
    pub rgb: Vec<u8>,
}

/// The eye direction (from the mesh towards the eye) and up vector of a named view: `iso`,
/// `x`, `-x`, `y`, `-y`, `z`, `-z`, or `X,Y,Z`. `None` for anything else.
pub fn named_view(name: &str) -> Option<(DVec3, DVec3)> {
    let eye = match name {
        "iso" => DVec3::new(1.0, -1.3, 0.9),
        "x" => DVec3::X,
        "-x" => DVec3::NEG_X,
        "y" => DVec3::Y,
        "-y" => DVec3::NEG_Y,
        "z" => DVec3::Z,
        "-z" => DVec3::NEG_Z,
        other => {
            let v: Vec<f64> = other
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .ok()?;
            if v.len() != 3 || v.iter().all(|&x| x == 0.0) || v.iter().any(|x| !x.is_finite()) {
                return None;
            }
            DVec3::new(v[0], v[1], v[2])
        }
    };
    let up = if eye.normalize().dot(DVec3::Z).abs() > 0.95 {
        DVec3::Y
    } else {
        DVec3::Z
    };
    Some((eye, up))
}

/// A square preview of `mesh` seen from `eye` (a direction from the mesh towards the eye,
/// as [`named_view`] gives), `size` pixels wide (clamped to 16..=8192).
pub fn preview(mesh: &Mesh, eye: DVec3, up: DVec3, size: usize) -> Image {
    let size = size.clamp(16, 8192);
    render(mesh, -eye, up, size, size)
}

/// [`preview`] with the front faces of triangle `t` coloured `colors[t]` (shaded); back faces
/// stay red.
pub fn preview_colored(
    mesh: &Mesh,
    eye: DVec3,
    up: DVec3,
    size: usize,
    colors: &[[u8; 3]],
) -> Image {
    let size = size.clamp(16, 8192);
    render_with(mesh, -eye, up, size, size, Some(colors), &[])
}

/// [`preview`] (coloured by `colors` when given) with the edges of the boxes `marks` (x, y, z
/// corners, e.g. where the solid folds) drawn over it in magenta.
pub fn preview_marked(
    mesh: &Mesh,
    eye: DVec3,
    up: DVec3,
    size: usize,
    colors: Option<&[[u8; 3]]>,
    marks: &[(DVec3, DVec3)],
) -> Image {
    let size = size.clamp(16, 8192);
    render_with(mesh, -eye, up, size, size, colors, marks)
}

/// A colour for `x` in 0..=1 on a blue (0) to green to yellow (1) ramp, like viridis; red is
/// kept for back faces.
pub fn ramp(x: f64) -> [u8; 3] {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let stops = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let k = stops.iter().rposition(|s| s.0 <= x).unwrap_or(0).min(3);
    let (a, b) = (stops[k], stops[k + 1]);
    let t = (x - a.0) / (b.0 - a.0);
    [0, 1, 2].map(|c| (a.1[c] + t * (b.1[c] - a.1[c])) as u8)
}

/// Renders `mesh` seen along `view` (from the eye towards the mesh), `up` roughly up.
pub fn render(mesh: &Mesh, view: DVec3, up: DVec3, width: usize, height: usize) -> Image {
    render_with(mesh, view, up, width, height, None, &[])
}

fn render_with(
    mesh: &Mesh,
    view: DVec3,
    up: DVec3,
    width: usize,
    height: usize,
    colors: Option<&[[u8; 3]]>,
    marks: &[(DVec3, DVec3)],
) -> Image {
    let mut canvas = Canvas::new(mesh.bounding_box(), view, up, width, height);
    canvas.draw(&|i| mesh.positions[i as usize], &mesh.triangles, colors);
    canvas.finish(marks)
}

/// A picture drawn triangle by triangle (a mesh that comes in batches), framed on a box
/// given first: [`Canvas::draw`] each batch, then [`Canvas::finish`].
#[derive(Debug, Clone)]
pub struct Canvas {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
    depth: Vec<f64>,
    center: DVec3,
    scale: f64,
    f: DVec3,
    r: DVec3,
    u: DVec3,
    light: DVec3,
}

impl Canvas {
    /// A white canvas framing the box `(lo, hi)`, seen along `view` (from the eye towards the
    /// box), `up` roughly up.
    pub fn new(
        (lo, hi): (DVec3, DVec3),
        view: DVec3,
        up: DVec3,
        width: usize,
        height: usize,
    ) -> Canvas {
        let center = 0.5 * (lo + hi);
        let f = view.normalize_or(DVec3::NEG_Z);
        let r = f.cross(up).normalize_or(DVec3::X);
        let u = r.cross(f);
        // Screen coordinates: x along r, y along u, depth along f.
        let radius = 0.5 * (hi - lo).length().max(1e-300);
        let scale = 0.95 * (width.min(height) as f64) / (2.0 * radius);
        Canvas {
            width,
            height,
            rgb: vec![255u8; width * height * 3],
            depth: vec![f64::INFINITY; width * height],
            center,
            scale,
            f,
            r,
            u,
            light: (-f + 0.6 * u - 0.4 * r).normalize(),
        }
    }

    /// A square canvas for [`preview`]'s view from `eye`.
    pub fn preview(bounds: (DVec3, DVec3), eye: DVec3, up: DVec3, size: usize) -> Canvas {
        let size = size.clamp(16, 8192);
        Canvas::new(bounds, -eye, up, size, size)
    }

    fn project(&self, p: DVec3) -> (f64, f64, f64) {
        let d = p - self.center;
        (
            self.width as f64 * 0.5 + d.dot(self.r) * self.scale,
            self.height as f64 * 0.5 - d.dot(self.u) * self.scale,
            d.dot(self.f),
        )
    }

    /// Draws `triangles` (vertex positions by id from `position`), the front faces of
    /// triangle `t` coloured `colors[t]` when given.
    pub fn draw(
        &mut self,
        position: &dyn Fn(u32) -> DVec3,
        triangles: &[[u32; 3]],
        colors: Option<&[[u8; 3]]>,
    ) {
        let (width, height, f, light) = (self.width, self.height, self.f, self.light);
        for (ti, t) in triangles.iter().enumerate() {
            let (a, b, c) = (position(t[0]), position(t[1]), position(t[2]));
            let n = (b - a).cross(c - a);
            let len = n.length();
            if len == 0.0 {
                continue;
            }
            let n = n / len;
            let front = n.dot(f) < 0.0;
            let shade = 0.25 + 0.75 * n.dot(light).abs();
            let color = if let (true, Some(cs)) = (front, colors) {
                let c = cs.get(ti).copied().unwrap_or([200, 200, 200]);
                let k = 0.35 + 0.65 * shade;
                c.map(|x| (x as f64 * k) as u8)
            } else if front {
                [
                    (150.0 * shade + 40.0) as u8,
                    (170.0 * shade + 40.0) as u8,
                    (200.0 * shade + 50.0) as u8,
                ]
            } else {
                [
                    (200.0 * shade + 55.0) as u8,
                    (40.0 * shade) as u8,
                    (40.0 * shade) as u8,
                ]
            };
            let (p0, p1, p2) = (self.project(a), self.project(b), self.project(c));
            let xmin = p0.0.min(p1.0).min(p2.0).floor().max(0.0) as usize;
            let xmax = (p0.0.max(p1.0).max(p2.0).ceil() as isize).min(width as isize - 1);
            let ymin = p0.1.min(p1.1).min(p2.1).floor().max(0.0) as usize;
            let ymax = (p0.1.max(p1.1).max(p2.1).ceil() as isize).min(height as isize - 1);
            if xmax < 0 || ymax < 0 {
                continue;
            }
            let area = (p1.0 - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (p1.1 - p0.1);
            if area.abs() < 1e-12 {
                continue;
            }
            for y in ymin..=ymax as usize {
                for x in xmin..=xmax as usize {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let w0 = ((p1.0 - px) * (p2.1 - py) - (p2.0 - px) * (p1.1 - py)) / area;
                    let w1 = ((p2.0 - px) * (p0.1 - py) - (p0.0 - px) * (p2.1 - py)) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = w0 * p0.2 + w1 * p1.2 + w2 * p2.2;
                    let i = y * width + x;
                    if z < self.depth[i] {
                        self.depth[i] = z;
                        self.rgb[3 * i..3 * i + 3].copy_from_slice(&color);
                    }
                }
            }
        }
    }

    /// The picture, with the edges of the boxes `marks` drawn over it in magenta, 2 pixels
    /// wide.
    pub fn finish(mut self, marks: &[(DVec3, DVec3)]) -> Image {
        let (width, height) = (self.width, self.height);
        for &(lo, hi) in marks {
            let corner = |i: usize| {
                DVec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                )
            };
            for (a, b) in [
                (0, 1),
                (2, 3),
                (4, 5),
                (6, 7),
                (0, 2),
                (1, 3),
                (4, 6),
                (5, 7),
                (0, 4),
                (1, 5),
                (2, 6),
                (3, 7),
            ] {
                let (p, q) = (self.project(corner(a)), self.project(corner(b)));
                let steps = ((q.0 - p.0).abs().max((q.1 - p.1).abs()).ceil() as usize)
                    .clamp(1, 4 * (width + height));
                for s in 0..=steps {
                    let t = s as f64 / steps as f64;
                    let (x, y) = (p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1));
                    for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                        let (px, py) = ((x + dx).floor(), (y + dy).floor());
                        if px >= 0.0 && py >= 0.0 && (px as usize) < width && (py as usize) < height
                        {
                            let i = py as usize * width + px as usize;
                            self.rgb[3 * i..3 * i + 3].copy_from_slice(&[230, 0, 230]);
                        }
                    }
                }
            }
        }
        Image {
            width,
            height,
            rgb: self.rgb,
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    /// The closed, outward unit cube of an all-material field.
    fn solid_cube() -> Mesh {
        let mut out = crate::extract::ExtractBuffer::default();
        crate::extract::extract(
            &crate::extract::FnField {
                cells: [4, 4, 4],
                f: |_, _, _| 1.0,
            },
            [4, 4, 4],
            &[(1.0, 0.0)],
            &|_, _| {},
            &mut out,
        )
        .unwrap();
        Mesh::from(out)
    }

    #[test]
    fn a_closed_outward_box_shows_no_back_faces() {
        let m = solid_cube();
        let img = render(&m, DVec3::new(-1.0, -0.8, -0.6), DVec3::Z, 64, 64);
        let red = img
            .rgb
            .chunks(3)
            .filter(|p| p[0] > 150 && p[1] < 60)
            .count();
        let drawn = img.rgb.chunks(3).filter(|p| p != &[255, 255, 255]).count();
        assert!(drawn > 500, "{drawn}");
        assert_eq!(red, 0);
        let mut flipped = m.clone();
        flipped.flip();
        let img = render(&flipped, DVec3::new(-1.0, -0.8, -0.6), DVec3::Z, 64, 64);
        let red = img
            .rgb
            .chunks(3)
            .filter(|p| p[0] > 150 && p[1] < 60)
            .count();
        assert!(red > 500);
    }

    #[test]
    fn marks_and_colours_are_drawn() {
        let m = solid_cube();
        let magenta = |img: &Image| img.rgb.chunks(3).filter(|p| p == &[230, 0, 230]).count();
        let plain = preview(&m, DVec3::new(1.0, 0.8, 0.6), DVec3::Z, 64);
        assert_eq!(magenta(&plain), 0);
        let box_ = (DVec3::splat(0.2), DVec3::splat(0.4));
        let colors = vec![ramp(1.0); m.triangles.len()];
        let img = preview_marked(
            &m,
            DVec3::new(1.0, 0.8, 0.6),
            DVec3::Z,
            64,
            Some(&colors),
            &[box_],
        );
        assert!(magenta(&img) > 20, "{}", magenta(&img));
        // Front faces take the ramp's yellow (shaded): more red and green than blue.
        let yellow = img
            .rgb
            .chunks(3)
            .filter(|p| p[0] > 100 && p[1] > 100 && p[2] < 60)
            .count();
        assert!(yellow > 500, "{yellow}");
    }

    #[test]
    fn views_parse() {
        assert_eq!(named_view("z"), Some((DVec3::Z, DVec3::Y)));
        assert_eq!(named_view("1,0,0"), Some((DVec3::X, DVec3::Z)));
        for bad in ["", "0,0,0", "1,2", "up", "1,x,2", "inf,0,0"] {
            assert_eq!(named_view(bad), None, "{bad}");
        }
    }
}
