//! Convex polytopes (rigid hulls, static boxes) and the queries between them:
//! a separating-axis test over face normals and edge–edge cross products with
//! a contact manifold of up to four points, and the closest point of a hull
//! to a point (a sphere's centre).
//!
//! Why a separating-axis test of our own rather than a geometry crate: a
//! hull here is particles, slightly deformed from its rest shape, and every
//! contact point must come out as barycentric weights on the particles of
//! the feature it lies on (a face's triangle, an edge, a vertex), which is
//! what the projection (`constraints/contact/body.rs`) moves. The test runs
//! on the particles' positions directly and each point it makes carries its
//! weights: no rebuilt shape, pose or conversion per substep.
//!
//! The axis chosen is the one of largest separation, with a tolerance that
//! keeps the first body's face over the second's and faces over edge pairs
//! when they nearly tie, so a resting stack keeps the same reference face from
//! one substep to the next instead of flipping between equal choices.
//! The face manifold clips the incident face (the other body's face most
//! opposed to the reference normal) against the reference face's side planes
//! (Sutherland–Hodgman) and keeps at most four points: the deepest, the one
//! farthest from it, and the two that span the largest area with them.
//! Each clipped point carries the two lines it lies on (incident edges,
//! reference sides), which with the two faces name it as its feature, the
//! same while the same features touch, whatever the clipping order.

use glam::DVec3;

use crate::bodies::Face;
use crate::math::normalize_or;

/// Largest number of vertices of one merged face.
const MAX_FACE: usize = crate::bodies::hull::MAX_HULL_POINTS;

/// A polytope's faces (polygons, counter-clockwise seen from outside) and
/// edges, in local vertex indices.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Topology {
    face_start: Vec<u16>,
    face_vertices: Vec<u16>,
    edges: Vec<[u16; 2]>,
    /// Per edge, its direction class (edges parallel at rest share one).
    edge_class: Vec<u16>,
    /// One edge of each class: the separating-axis test's edge directions.
    class_edge: Vec<u16>,
}

impl Topology {
    /// Merges coplanar `faces` of the rest shape `rest` into polygons and
    /// finds the edges. `None` when a merged face has more than
    /// [`MAX_FACE`] vertices.
    pub(crate) fn from_faces(rest: &[DVec3], faces: &[Face]) -> Option<Topology> {
        let scale = rest
            .iter()
            .map(|p| p.length())
            .fold(0.0, f64::max)
            .max(1e-9);
        let centre = rest.iter().fold(DVec3::ZERO, |a, p| a + *p) / rest.len() as f64;
        // Group faces by plane.
        let mut planes: Vec<(DVec3, f64, Vec<u16>)> = Vec::new();
        for face in faces {
            let v = face.vertices();
            let mut normal = DVec3::ZERO;
            for k in 0..v.len() {
                let (a, b) = (rest[v[k] as usize], rest[v[(k + 1) % v.len()] as usize]);
                normal += (a - centre).cross(b - centre);
            }
            let mut normal = normalize_or(normal, DVec3::Y);
            if normal.dot(rest[v[0] as usize] - centre) < 0.0 {
                normal = -normal;
            }
            let offset = (rest[v[0] as usize] - centre).dot(normal);
            let same = planes
                .iter_mut()
                .find(|(n, d, _)| n.dot(normal) > 1.0 - 1e-9 && (d - offset).abs() < 1e-7 * scale);
            let members = match same {
                Some((_, _, members)) => members,
                None => {
                    planes.push((normal, offset, Vec::new()));
                    &mut planes.last_mut()?.2
                }
            };
            for &i in v {
                if !members.contains(&(i as u16)) {
                    members.push(i as u16);
                }
            }
        }
        let mut face_start = vec![0u16];
        let mut face_vertices = Vec::new();
        for (normal, _, members) in &planes {
            if members.len() > MAX_FACE {
                return None;
            }
            // Counter-clockwise about the normal, around the members' centroid.
            let mid = members
                .iter()
                .fold(DVec3::ZERO, |a, &i| a + rest[i as usize])
                / members.len() as f64;
            let u = normalize_or(
                rest[members[0] as usize] - mid,
                normal.any_orthonormal_vector(),
            );
            let w = normal.cross(u);
            let mut ordered: Vec<(f64, u16)> = members
                .iter()
                .map(|&i| {
                    let d = rest[i as usize] - mid;
                    (d.dot(w).atan2(d.dot(u)), i)
                })
                .collect();
            ordered.sort_by(|l, r| l.0.total_cmp(&r.0).then(l.1.cmp(&r.1)));
            face_vertices.extend(ordered.iter().map(|&(_, i)| i));
            face_start.push(face_vertices.len() as u16);
        }
        let mut edges: Vec<[u16; 2]> = Vec::new();
        for f in 0..face_start.len() - 1 {
            let v = &face_vertices[face_start[f] as usize..face_start[f + 1] as usize];
            for k in 0..v.len() {
                let (a, b) = (v[k], v[(k + 1) % v.len()]);
                let edge = [a.min(b), a.max(b)];
                if !edges.contains(&edge) {
                    edges.push(edge);
                }
            }
        }
        let mut class_edge: Vec<u16> = Vec::new();
        let mut edge_class = Vec::with_capacity(edges.len());
        for (e, &[a, b]) in edges.iter().enumerate() {
            let d = normalize_or(rest[b as usize] - rest[a as usize], DVec3::X);
            let class = class_edge.iter().position(|&k| {
                let [p, q] = edges[k as usize];
                let other = normalize_or(rest[q as usize] - rest[p as usize], DVec3::X);
                d.cross(other).length() < 1e-9
            });
            edge_class.push(match class {
                Some(c) => c as u16,
                None => {
                    class_edge.push(e as u16);
                    (class_edge.len() - 1) as u16
                }
            });
        }
        Some(Topology {
            face_start,
            face_vertices,
            edges,
            edge_class,
            class_edge,
        })
    }

    pub(crate) fn face_count(&self) -> usize {
        self.face_start.len() - 1
    }

    fn face(&self, f: usize) -> &[u16] {
        &self.face_vertices[self.face_start[f] as usize..self.face_start[f + 1] as usize]
    }
}

/// A polytope at one moment: its topology, vertex positions and the planes of
/// its faces (computed once per substep, shared by every pair it is in).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frame<'a> {
    pub topology: &'a Topology,
    pub vertices: &'a [DVec3],
    /// Per face: unit outward normal (Newell's method) and centroid.
    pub normals: &'a [DVec3],
    pub centres: &'a [DVec3],
    pub centre: DVec3,
}

/// Fills the face planes of `vertices` under `topology`; returns the centre.
pub(crate) fn face_planes(
    topology: &Topology,
    vertices: &[DVec3],
    normals: &mut Vec<DVec3>,
    centres: &mut Vec<DVec3>,
) -> DVec3 {
    let origin = vertices[0];
    let centre = vertices.iter().fold(DVec3::ZERO, |a, p| a + (*p - origin))
        / vertices.len() as f64
        + origin;
    for f in 0..topology.face_count() {
        let v = topology.face(f);
        let mut normal = DVec3::ZERO;
        let mut sum = DVec3::ZERO;
        for k in 0..v.len() {
            let a = vertices[v[k] as usize] - centre;
            let b = vertices[v[(k + 1) % v.len()] as usize] - centre;
            normal += a.cross(b);
            sum += a;
        }
        normals.push(normalize_or(normal, DVec3::Y));
        centres.push(centre + sum / v.len() as f64);
    }
    centre
}

/// Barycentric weights of a point on a feature, over local vertex indices.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Weights {
    pub vertex: [u16; 3],
    pub weight: [f64; 3],
    pub count: u8,
}

impl Weights {
    fn edge(a: u16, b: u16, t: f64) -> Self {
        Self {
            vertex: [a, b, 0],
            weight: [1.0 - t, t, 0.0],
            count: 2,
        }
    }
}

/// One point of a manifold: where it lies on the lower body (the one the
/// normal points away from) and on the upper one, their separation along the
/// normal (negative: overlapping), and the features that made it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ManifoldPoint {
    pub lower: Weights,
    pub upper: Weights,
    pub separation: f64,
    /// Which features of the two polytopes made the point ([`feature`]):
    /// the same while the same faces, edges or vertices touch, so a point
    /// can be matched from one substep to the next (Box2D's
    /// `b2ContactFeature`).
    pub feature: u64,
}

/// The kinds of manifold point, the top byte of a [`ManifoldPoint::feature`].
pub(crate) mod feature {
    /// A face point with the first polytope's face as the reference.
    pub const FIRST_FACE: u64 = 1;
    /// A face point with the second polytope's face as the reference.
    pub const SECOND_FACE: u64 = 2;
    /// The closest points of an edge of each.
    pub const EDGES: u64 = 3;
    /// The incident polytope's deepest vertex, beside the clipped face.
    pub const FIRST_VERTEX: u64 = 4;
    pub const SECOND_VERTEX: u64 = 5;
    /// A label of a clipped point's line: the reference face's side `k`
    /// (incident edges are labelled by their position on the incident face).
    pub const SIDE: u16 = 0x100;

    /// `kind`, then three 16-bit fields.
    pub fn pack(kind: u64, x: u16, y: u16, z: u16) -> u64 {
        kind << 56 | u64::from(x) << 32 | u64::from(y) << 16 | u64::from(z)
    }
}

/// Up to four points and their common normal, from `lower` to `upper`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Manifold {
    pub points: [Option<ManifoldPoint>; 4],
    pub normal: DVec3,
    /// Whether `lower` is the first polytope given.
    pub first_is_lower: bool,
}

/// The face of `a` whose plane `b`'s vertices are farthest above (its
/// separation: negative when every face has `b` partly behind it).
fn face_query(a: &Frame<'_>, b: &Frame<'_>) -> (usize, f64) {
    let mut best = (0, f64::NEG_INFINITY);
    for f in 0..a.normals.len() {
        let (n, c) = (a.normals[f], a.centres[f]);
        let s = b
            .vertices
            .iter()
            .map(|v| (*v - c).dot(n))
            .fold(f64::INFINITY, f64::min);
        if s > best.1 {
            best = (f, s);
        }
    }
    best
}

fn edge_direction(frame: &Frame<'_>, edge: u16) -> DVec3 {
    let [p, q] = frame.topology.edges[edge as usize];
    frame.vertices[q as usize] - frame.vertices[p as usize]
}

fn project(vertices: &[DVec3], n: DVec3) -> (f64, f64) {
    vertices
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            let d = v.dot(n);
            (lo.min(d), hi.max(d))
        })
}

/// The edge-pair axis of largest separation: `(class of a, class of b,
/// normal from a towards b, separation)`.
fn edge_query(a: &Frame<'_>, b: &Frame<'_>) -> Option<(u16, u16, DVec3, f64)> {
    let mut best: Option<(u16, u16, DVec3, f64)> = None;
    let towards = b.centre - a.centre;
    for (ca, &ea) in a.topology.class_edge.iter().enumerate() {
        let da = edge_direction(a, ea);
        for (cb, &eb) in b.topology.class_edge.iter().enumerate() {
            let db = edge_direction(b, eb);
            let cross = da.cross(db);
            let length = cross.length();
            if length <= 1e-6 * da.length() * db.length() {
                continue;
            }
            let mut n = cross / length;
            if n.dot(towards) < 0.0 {
                n = -n;
            }
            let (_, a_hi) = project(a.vertices, n);
            let (b_lo, _) = project(b.vertices, n);
            let s = b_lo - a_hi;
            if best.is_none_or(|(_, _, _, bs)| s > bs) {
                best = Some((ca as u16, cb as u16, n, s));
            }
        }
    }
    best
}

/// The contact manifold of two polytopes whose separation is below `reach`,
/// or `None` when some axis separates them by more. `tolerance` (m) is how
/// much better another axis must be to replace the first polytope's face.
pub(crate) fn manifold(
    a: &Frame<'_>,
    b: &Frame<'_>,
    reach: f64,
    tolerance: f64,
) -> Option<Manifold> {
    let (face_a, sep_a) = face_query(a, b);
    if sep_a > reach {
        return None;
    }
    let (face_b, sep_b) = face_query(b, a);
    if sep_b > reach {
        return None;
    }
    let edges = edge_query(a, b);
    if let Some((_, _, _, s)) = edges
        && s > reach
    {
        return None;
    }
    let best_face = sep_a.max(sep_b);
    if let Some((ca, cb, n, s)) = edges
        && s > best_face + tolerance
    {
        return edge_manifold(a, b, ca, cb, n);
    }
    if sep_b > sep_a + tolerance {
        face_manifold(b, a, face_b, reach, false)
    } else {
        face_manifold(a, b, face_a, reach, true)
    }
}

/// The supporting edge of `frame` in `class` along `n` (largest when `max`).
fn supporting_edge(frame: &Frame<'_>, class: u16, n: DVec3, max: bool) -> u16 {
    let topology = frame.topology;
    let mut best = (0u16, f64::NEG_INFINITY);
    for (e, &c) in topology.edge_class.iter().enumerate() {
        if c != class {
            continue;
        }
        let [p, q] = topology.edges[e];
        let d = (frame.vertices[p as usize] + frame.vertices[q as usize]).dot(n);
        let d = if max { d } else { -d };
        if d > best.1 {
            best = (e as u16, d);
        }
    }
    best.0
}

/// Parameters `(s, t)` of the closest points of segments `p0 + s (p1 - p0)`
/// and `q0 + t (q1 - q0)`, each clamped to `[0, 1]`.
pub(crate) fn closest_on_segments(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> (f64, f64) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    if a <= 1e-300 && e <= 1e-300 {
        return (0.0, 0.0);
    }
    if a <= 1e-300 {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(r);
    if e <= 1e-300 {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denominator = a * e - b * b;
    let mut s = if denominator > 1e-12 * a * e {
        ((b * f - c * e) / denominator).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

fn edge_manifold(a: &Frame<'_>, b: &Frame<'_>, ca: u16, cb: u16, n: DVec3) -> Option<Manifold> {
    let ea = supporting_edge(a, ca, n, true);
    let eb = supporting_edge(b, cb, n, false);
    let [a0, a1] = a.topology.edges[ea as usize];
    let [b0, b1] = b.topology.edges[eb as usize];
    let (pa0, pa1) = (a.vertices[a0 as usize], a.vertices[a1 as usize]);
    let (pb0, pb1) = (b.vertices[b0 as usize], b.vertices[b1 as usize]);
    let (s, t) = closest_on_segments(pa0, pa1, pb0, pb1);
    let (xa, xb) = (pa0 + (pa1 - pa0) * s, pb0 + (pb1 - pb0) * t);
    let mut manifold = Manifold {
        normal: n,
        first_is_lower: true,
        ..Manifold::default()
    };
    manifold.points[0] = Some(ManifoldPoint {
        lower: Weights::edge(a0, a1, s),
        upper: Weights::edge(b0, b1, t),
        separation: (xb - xa).dot(n),
        feature: feature::pack(feature::EDGES, ea, eb, 0),
    });
    Some(manifold)
}

/// Barycentric weights of `x` (near the polygon's plane) on the polygon
/// `face` of `vertices`, by the fan triangle it falls in best, clamped to it.
pub(crate) fn polygon_weights(vertices: &[DVec3], face: &[u16], x: DVec3) -> Weights {
    let v = |k: usize| vertices[face[k] as usize];
    let mut best = (Weights::default(), f64::NEG_INFINITY);
    for k in 1..face.len() - 1 {
        let (a, b, c) = (v(0), v(k), v(k + 1));
        let (e0, e1, e2) = (b - a, c - a, x - a);
        let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
        let (d20, d21) = (e2.dot(e0), e2.dot(e1));
        let det = d00 * d11 - d01 * d01;
        if det.abs() <= f64::MIN_POSITIVE {
            continue;
        }
        let wb = (d11 * d20 - d01 * d21) / det;
        let wc = (d00 * d21 - d01 * d20) / det;
        let wa = 1.0 - wb - wc;
        let least = wa.min(wb).min(wc);
        if least > best.1 {
            best = (
                Weights {
                    vertex: [face[0], face[k], face[k + 1]],
                    weight: [wa, wb, wc],
                    count: 3,
                },
                least,
            );
        }
    }
    let mut w = best.0;
    if w.count == 0 {
        return Weights {
            vertex: [face[0], 0, 0],
            weight: [1.0, 0.0, 0.0],
            count: 1,
        };
    }
    let clamped = w.weight.map(|x| x.max(0.0));
    let sum: f64 = clamped.iter().sum();
    w.weight = clamped.map(|x| x / sum);
    w
}

/// A vertex of the clipped incident face and the labels of the lines it
/// lies on: the edge coming into it and the one going out (an incident edge
/// by its position on the face, or a reference side, [`feature::SIDE`]` | k`).
/// The two labels name the point whatever the clipping order: an incident
/// vertex is two incident edges, a crossing an incident edge and a side, a
/// reference corner inside the incident face two sides.
#[derive(Clone, Copy, Debug)]
struct Clipped {
    at: DVec3,
    into: u16,
    out: u16,
}

impl Clipped {
    fn labels(&self) -> (u16, u16) {
        (self.into.min(self.out), self.into.max(self.out))
    }
}

/// Clips `polygon` to the half-space `(p - point)·inward >= 0`, the
/// reference face's side labelled `side`.
fn clip(
    polygon: &mut Vec<Clipped>,
    scratch: &mut Vec<Clipped>,
    point: DVec3,
    inward: DVec3,
    side: u16,
) {
    scratch.clear();
    for k in 0..polygon.len() {
        let (p, q) = (polygon[k], polygon[(k + 1) % polygon.len()]);
        let (dp, dq) = ((p.at - point).dot(inward), (q.at - point).dot(inward));
        if dp >= 0.0 {
            scratch.push(p);
        }
        if (dp >= 0.0) != (dq >= 0.0) {
            let at = p.at + (q.at - p.at) * (dp / (dp - dq));
            // The crossing lies on `p`'s outgoing line and on the side: leaving,
            // the clipped face goes on along the side; entering, along `p`'s line.
            let (into, out) = if dp >= 0.0 {
                (p.out, side)
            } else {
                (side, p.out)
            };
            scratch.push(Clipped { at, into, out });
        }
    }
    std::mem::swap(polygon, scratch);
}

/// The face manifold with `reference`'s face `face` as the reference.
fn face_manifold(
    reference: &Frame<'_>,
    incident: &Frame<'_>,
    face: usize,
    reach: f64,
    first_is_lower: bool,
) -> Option<Manifold> {
    let n = reference.normals[face];
    let centre = reference.centres[face];
    let incident_face = (0..incident.normals.len())
        .min_by(|&l, &r| {
            incident.normals[l]
                .dot(n)
                .total_cmp(&incident.normals[r].dot(n))
        })
        .unwrap_or(0);
    let incident_vertices = incident.topology.face(incident_face);
    let count = incident_vertices.len() as u16;
    let mut polygon: Vec<Clipped> = incident_vertices
        .iter()
        .enumerate()
        .map(|(k, &i)| Clipped {
            at: incident.vertices[i as usize],
            into: (k as u16 + count - 1) % count,
            out: k as u16,
        })
        .collect();
    let mut scratch = Vec::with_capacity(polygon.len() * 2);
    let reference_vertices = reference.topology.face(face);
    for k in 0..reference_vertices.len() {
        let p = reference.vertices[reference_vertices[k] as usize];
        let q = reference.vertices[reference_vertices[(k + 1) % reference_vertices.len()] as usize];
        clip(
            &mut polygon,
            &mut scratch,
            p,
            n.cross(q - p),
            feature::SIDE | k as u16,
        );
        if polygon.is_empty() {
            break;
        }
    }
    let (face_kind, vertex_kind) = if first_is_lower {
        (feature::FIRST_FACE, feature::FIRST_VERTEX)
    } else {
        (feature::SECOND_FACE, feature::SECOND_VERTEX)
    };
    let (face, incident_face) = (face as u16, incident_face as u16);
    let mut candidates: Vec<Candidate> = polygon
        .into_iter()
        .map(|p| {
            let (lo, hi) = p.labels();
            Candidate {
                at: p.at,
                separation: (p.at - centre).dot(n),
                feature: feature::pack(face_kind, face << 8 | incident_face, lo, hi),
            }
        })
        .filter(|c| c.separation < reach)
        .collect();
    if candidates.is_empty() {
        // The clipped incident face lies wholly beyond reach; the nearest
        // incident vertex can still be the contact (a corner on a face).
        let (vertex, deepest, s) = incident
            .vertices
            .iter()
            .enumerate()
            .map(|(i, v)| (i as u16, *v, (*v - centre).dot(n)))
            .min_by(|l, r| l.2.total_cmp(&r.2))?;
        if s >= reach {
            return None;
        }
        candidates.push(Candidate {
            at: deepest,
            separation: s,
            feature: feature::pack(vertex_kind, face, vertex, 0),
        });
    }
    reduce(&mut candidates, n);
    let mut manifold = Manifold {
        normal: n,
        first_is_lower,
        ..Manifold::default()
    };
    for (slot, c) in manifold.points.iter_mut().zip(&candidates) {
        let (p, s) = (c.at, c.separation);
        *slot = Some(ManifoldPoint {
            lower: polygon_weights(reference.vertices, reference_vertices, p - n * s),
            upper: polygon_weights(incident.vertices, incident_vertices, p),
            separation: s,
            feature: c.feature,
        });
    }
    Some(manifold)
}

/// A point of the clipped incident face: where, its separation from the
/// reference face, and its [`ManifoldPoint::feature`].
#[derive(Clone, Copy, Debug)]
struct Candidate {
    at: DVec3,
    separation: f64,
    feature: u64,
}

/// Keeps at most four of `points`: the deepest, the
/// farthest from it, then those spanning the largest area with them.
fn reduce(points: &mut Vec<Candidate>, n: DVec3) {
    if points.len() <= 4 {
        return;
    }
    let take = |points: &mut Vec<Candidate>, k: usize, kept: &mut Vec<Candidate>| {
        kept.push(points.swap_remove(k));
    };
    let mut kept = Vec::with_capacity(4);
    let deepest = (0..points.len())
        .min_by(|&l, &r| points[l].separation.total_cmp(&points[r].separation))
        .unwrap_or(0);
    take(points, deepest, &mut kept);
    let farthest = |points: &[Candidate], score: &dyn Fn(DVec3) -> f64| {
        (0..points.len())
            .max_by(|&l, &r| score(points[l].at).total_cmp(&score(points[r].at)))
            .unwrap_or(0)
    };
    let p0 = kept[0].at;
    let k = farthest(points, &|p| (p - p0).length_squared());
    take(points, k, &mut kept);
    let p1 = kept[1].at;
    let area = |a: DVec3, b: DVec3, c: DVec3| (b - a).cross(c - a).dot(n);
    let k = farthest(points, &|p| area(p0, p1, p).abs());
    take(points, k, &mut kept);
    let p2 = kept[2].at;
    // The fourth: the one adding most area outside the triangle's edges.
    let sign = area(p0, p1, p2).signum();
    let outside = |p: DVec3| {
        [(p0, p1), (p1, p2), (p2, p0)]
            .iter()
            .map(|&(u, v)| -sign * area(u, v, p))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let k = farthest(points, &outside);
    take(points, k, &mut kept);
    *points = kept;
}

/// The point of a polytope nearest `s`: its weights on the feature, the
/// point, the unit normal out of the polytope towards `s` and the signed
/// distance (negative inside, then through the face least deep).
pub(crate) fn closest_to_point(frame: &Frame<'_>, s: DVec3) -> (Weights, DVec3, DVec3, f64) {
    let topology = frame.topology;
    let (mut deepest, mut deepest_distance) = (0, f64::NEG_INFINITY);
    for f in 0..frame.normals.len() {
        let d = (s - frame.centres[f]).dot(frame.normals[f]);
        if d > deepest_distance {
            (deepest, deepest_distance) = (f, d);
        }
    }
    if deepest_distance <= 0.0 {
        let n = frame.normals[deepest];
        let x = s - n * deepest_distance;
        let w = polygon_weights(frame.vertices, topology.face(deepest), x);
        return (w, x, n, deepest_distance);
    }
    let mut best = (Weights::default(), s, DVec3::Y, f64::INFINITY);
    for f in 0..frame.normals.len() {
        let (n, c) = (frame.normals[f], frame.centres[f]);
        let height = (s - c).dot(n);
        if height <= 0.0 {
            continue;
        }
        let face = topology.face(f);
        let x = s - n * height;
        let inside = (0..face.len()).all(|k| {
            let p = frame.vertices[face[k] as usize];
            let q = frame.vertices[face[(k + 1) % face.len()] as usize];
            (x - p).dot(n.cross(q - p)) >= 0.0
        });
        if inside {
            if height < best.3 {
                best = (polygon_weights(frame.vertices, face, x), x, n, height);
            }
            continue;
        }
        for k in 0..face.len() {
            let (i, j) = (face[k], face[(k + 1) % face.len()]);
            let (p, q) = (frame.vertices[i as usize], frame.vertices[j as usize]);
            let pq = q - p;
            let t = ((s - p).dot(pq) / pq.length_squared().max(1e-300)).clamp(0.0, 1.0);
            let y = p + pq * t;
            let d = (s - y).length();
            if d < best.3 {
                best = (Weights::edge(i, j, t), y, normalize_or(s - y, n), d);
            }
        }
    }
    best
}
