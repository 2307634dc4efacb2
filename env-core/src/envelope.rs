//! The wheel envelope perimeter L (paper section 2.3, Figs 3–4, eqs 10–17):
//! the length of a band wrapped around the sprocket, road wheels, idler and
//! support rollers of one track system, on their running radii.
//!
//! The circles are given in loop order, counter-clockwise in the side view (x
//! forward, z up): sprocket (rear), road wheels rear to front, idler, support
//! rollers front to rear. The band runs outside them: between consecutive
//! circles along their common external tangent (eqs 10–12), and around each
//! circle it touches along an arc (eq. 13).
//!
//! Road wheels follow the paper's two situations. Each is judged against the
//! common external tangent of its two loop neighbours (the "lower tangent line"
//! of w1 and w3):
//! - **subsided**: its rim reaches beyond that line, so the band wraps an arc
//!   of it (Fig. 3(b), eq. 13);
//! - **lifted**: its rim stays inside, so the ground holds the track against
//!   it at one point B and the band bends inwards there (Fig. 3(c),
//!   eqs 14–16). B is the rim point along the outward normal of the
//!   neighbours' tangent line; with equal radii this is the normal to the line
//!   joining their centres, as the paper defines γ.
//!
//! Guide wheels (sprocket, idler, rollers) are touched only where they reach
//! beyond the band stretched between their neighbours; a roller the track has
//! lifted off is left out. With no lifted road wheel, L is the perimeter of the
//! convex hull of the circles.

use nalgebra::Vector2;
use std::f64::consts::TAU;
use thiserror::Error;

/// How the track meets a circle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A road wheel: the ground keeps the track against it (subsided or lifted).
    RoadWheel,
    /// Sprocket, idler or support roller: touched only if it reaches the band.
    Guide,
}

/// One wheel or roller of the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre in the side plane (m).
    pub centre: Vector2<f64>,
    /// Running radius (m).
    pub radius: f64,
    /// Road wheel or guide.
    pub role: Role,
}

impl Circle {
    /// A circle from its centre `[x, z]` (m), radius (m) and role.
    pub fn new(centre: [f64; 2], radius: f64, role: Role) -> Self {
        Self {
            centre: Vector2::new(centre[0], centre[1]),
            radius,
            role,
        }
    }
}

/// How the band meets one circle of the input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Contact {
    /// The band wraps an arc from the angle where it arrives to the angle
    /// where it leaves, both measured at the centre from +x (rad);
    /// `length` = R · (exit − entry) (m, eq. 13).
    Wrapped {
        entry_angle: f64,
        exit_angle: f64,
        length: f64,
    },
    /// A lifted road wheel, touched at one point (m) at angle γ (rad) from +x
    /// seen from the centre (eq. 14).
    Point { point: Vector2<f64>, angle: f64 },
    /// Not touched: a guide wheel inside the band.
    Clear,
}

/// A straight span of the band between two touched circles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    /// Index of the circle the span leaves.
    pub from: usize,
    /// Index of the circle the span reaches.
    pub to: usize,
    /// Where it leaves `from` (m).
    pub start: Vector2<f64>,
    /// Where it reaches `to` (m).
    pub end: Vector2<f64>,
    /// Its length (m).
    pub length: f64,
}

/// The envelope and its decomposition.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// L, the envelope perimeter (m): the sum of the spans and arcs.
    pub length: f64,
    /// How the band meets each input circle, in input order.
    pub contacts: Vec<Contact>,
    /// The straight spans in loop order, starting from the first touched circle.
    pub spans: Vec<Span>,
}

impl Envelope {
    /// Total length of the straight spans (m).
    pub fn straight_length(&self) -> f64 {
        self.spans.iter().map(|s| s.length).sum()
    }

    /// Total length of the wrapped arcs (m).
    pub fn wrapped_length(&self) -> f64 {
        self.contacts
            .iter()
            .map(|c| match c {
                Contact::Wrapped { length, .. } => *length,
                _ => 0.0,
            })
            .sum()
    }
}

/// Why an envelope could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EnvelopeError {
    #[error("an envelope needs at least 2 circles, got {0}")]
    TooFewCircles(usize),
    #[error("circle {index}: {field} = {value} must be finite")]
    NotFinite {
        index: usize,
        field: &'static str,
        value: f64,
    },
    #[error("circle {index}: radius = {value} m must be finite and positive")]
    BadRadius { index: usize, value: f64 },
    #[error(
        "the circles must be listed counter-clockwise (x forward, z up); their centres run clockwise"
    )]
    Clockwise,
    #[error(
        "circles {a} and {b} overlap so far (centre distance {distance} m, radii differ by {radius_difference} m) that they have no common tangent"
    )]
    Nested {
        a: usize,
        b: usize,
        distance: f64,
        radius_difference: f64,
    },
    #[error(
        "θref: L(θ) = {target} m has no solution in the arm travel [{theta_min}, {theta_max}] rad, where L runs from {l_at_min} m to {l_at_max} m"
    )]
    NoThetaRef {
        target: f64,
        theta_min: f64,
        theta_max: f64,
        l_at_min: f64,
        l_at_max: f64,
    },
}

/// A touched item of the loop: a wrapped circle, or the point B of a lifted
/// road wheel (a circle of radius zero).
#[derive(Debug, Clone, Copy)]
struct Node {
    index: usize,
    centre: Vector2<f64>,
    radius: f64,
}

/// The common external tangent from `a` to `b` with the band outside (on the
/// right of a counter-clockwise loop): its unit outward normal n, with the
/// tangent points at `a.centre + a.radius n` and `b.centre + b.radius n`.
fn tangent_normal(a: &Node, b: &Node) -> Result<Vector2<f64>, EnvelopeError> {
    let delta = b.centre - a.centre;
    let distance = delta.norm();
    let radius_difference = a.radius - b.radius;
    if distance <= radius_difference.abs() {
        return Err(EnvelopeError::Nested {
            a: a.index,
            b: b.index,
            distance,
            radius_difference: radius_difference.abs(),
        });
    }
    // eqs 10–12, in vector form: n makes (b − a)·n = R_a − R_b, n·right > 0.
    let d = delta / distance;
    let right = Vector2::new(d.y, -d.x);
    let sin = radius_difference / distance;
    let cos = (1.0 - sin * sin).sqrt();
    Ok(cos * right + sin * d)
}

/// How far `c` reaches beyond the external tangent from `a` to `b` (m):
/// positive if its rim crosses the band stretched between them.
fn protrusion(a: &Node, b: &Node, c: &Node) -> Result<f64, EnvelopeError> {
    let n = tangent_normal(a, b)?;
    Ok(n.dot(&(c.centre - a.centre)) + c.radius - a.radius)
}

fn node(index: usize, c: &Circle) -> Node {
    Node {
        index,
        centre: c.centre,
        radius: c.radius,
    }
}

/// Turning angle of the outward normal from `n_in` to `n_out`, in [0, 2π).
/// Rounding can make a zero wrap come out a hair negative; that is zero, not
/// a full turn.
fn wrap_angle(n_in: &Vector2<f64>, n_out: &Vector2<f64>) -> f64 {
    let turn = n_in.perp(n_out).atan2(n_in.dot(n_out));
    if turn < -1e-9 {
        turn + TAU
    } else {
        turn.max(0.0)
    }
}

/// L and its decomposition for `circles` in counter-clockwise loop order.
pub fn envelope(circles: &[Circle]) -> Result<Envelope, EnvelopeError> {
    let n = circles.len();
    if n < 2 {
        return Err(EnvelopeError::TooFewCircles(n));
    }
    for (index, c) in circles.iter().enumerate() {
        for (field, value) in [("x", c.centre.x), ("z", c.centre.y)] {
            if !value.is_finite() {
                return Err(EnvelopeError::NotFinite {
                    index,
                    field,
                    value,
                });
            }
        }
        if !(c.radius.is_finite() && c.radius > 0.0) {
            return Err(EnvelopeError::BadRadius {
                index,
                value: c.radius,
            });
        }
    }
    // Two circles have one belt whichever way round; more must run
    // counter-clockwise.
    let twice_area: f64 = (0..n)
        .map(|i| circles[i].centre.perp(&circles[(i + 1) % n].centre))
        .sum();
    if n > 2 && twice_area <= 0.0 {
        return Err(EnvelopeError::Clockwise);
    }

    // Road wheels: subsided or lifted, against their loop neighbours (the
    // paper's rule, which looks at the neighbouring wheels themselves).
    let mut nodes: Vec<Node> = Vec::with_capacity(n);
    let mut lifted: Vec<Option<f64>> = vec![None; n];
    for (i, c) in circles.iter().enumerate() {
        let mut item = node(i, c);
        if c.role == Role::RoadWheel && n > 2 {
            let prev = node((i + n - 1) % n, &circles[(i + n - 1) % n]);
            let next = node((i + 1) % n, &circles[(i + 1) % n]);
            if protrusion(&prev, &next, &item)? < 0.0 {
                let normal = tangent_normal(&prev, &next)?;
                // eq. 14: B = centre + R (cos γ, sin γ)
                item.centre = c.centre + c.radius * normal;
                item.radius = 0.0;
                lifted[i] = Some(normal.y.atan2(normal.x));
            }
        }
        nodes.push(item);
    }

    // Guides the band does not reach drop out; dropping one can uncover
    // another, so repeat until none drops.
    loop {
        let m = nodes.len();
        let drop = (0..m).find_map(|k| {
            let item = &nodes[k];
            if circles[item.index].role != Role::Guide || m <= 2 {
                return None;
            }
            match protrusion(&nodes[(k + m - 1) % m], &nodes[(k + 1) % m], item) {
                Ok(p) if p < 0.0 => Some(Ok(k)),
                Ok(_) => None,
                Err(e) => Some(Err(e)),
            }
        });
        match drop {
            Some(k) => {
                nodes.remove(k?);
            }
            None => break,
        }
    }

    // Spans between consecutive touched items (eqs 10–12, 16), then arcs.
    let m = nodes.len();
    let mut normals = Vec::with_capacity(m);
    let mut spans = Vec::with_capacity(m);
    for k in 0..m {
        let (a, b) = (&nodes[k], &nodes[(k + 1) % m]);
        let normal = tangent_normal(a, b)?;
        let start = a.centre + a.radius * normal;
        let end = b.centre + b.radius * normal;
        spans.push(Span {
            from: a.index,
            to: b.index,
            start,
            end,
            length: (end - start).norm(),
        });
        normals.push(normal);
    }
    let mut contacts = vec![Contact::Clear; n];
    for k in 0..m {
        let item = &nodes[k];
        let (n_in, n_out) = (&normals[(k + m - 1) % m], &normals[k]);
        contacts[item.index] = match lifted[item.index] {
            Some(angle) => Contact::Point {
                point: item.centre,
                angle,
            },
            None => {
                let entry_angle = n_in.y.atan2(n_in.x);
                let turn = wrap_angle(n_in, n_out);
                Contact::Wrapped {
                    entry_angle,
                    exit_angle: entry_angle + turn,
                    // eq. 13
                    length: item.radius * turn,
                }
            }
        };
    }
    let mut envelope = Envelope {
        length: 0.0,
        contacts,
        spans,
    };
    envelope.length = envelope.straight_length() + envelope.wrapped_length();
    Ok(envelope)
}

/// Solves L(θ) = `target` for θ in `[theta_min, theta_max]` (eq. 17), where
/// `length_at` gives L (m) for an arm angle θ (rad).
///
/// The root is bracketed by the end stops; if L(θ) − target has the same sign
/// at both, there is no solution in the travel and the error says what L
/// spans there. Inside the bracket the Illinois variant of regula falsi
/// converges superlinearly and never leaves the bracket; it stops at
/// |L − target| ≤ 1e-10 m or a bracket of 1e-12 rad.
pub fn solve_theta<F>(
    mut length_at: F,
    target: f64,
    theta_min: f64,
    theta_max: f64,
) -> Result<f64, EnvelopeError>
where
    F: FnMut(f64) -> Result<f64, EnvelopeError>,
{
    let (l_at_min, l_at_max) = (length_at(theta_min)?, length_at(theta_max)?);
    let (mut a, mut b) = (theta_min, theta_max);
    let (mut fa, mut fb) = (l_at_min - target, l_at_max - target);
    if fa == 0.0 {
        return Ok(a);
    }
    if fb == 0.0 {
        return Ok(b);
    }
    if fa.signum() == fb.signum() || !target.is_finite() {
        return Err(EnvelopeError::NoThetaRef {
            target,
            theta_min,
            theta_max,
            l_at_min,
            l_at_max,
        });
    }
    let mut side = 0i8;
    for _ in 0..200 {
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = length_at(c)? - target;
        if fc.abs() <= 1e-10 || (b - a).abs() <= 1e-12 {
            return Ok(c);
        }
        if fc.signum() == fb.signum() {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    Ok((a * fb - b * fa) / (fb - fa))
}
