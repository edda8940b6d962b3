//! Each projection is the mass-weighted minimal displacement (the seed's
//! `argmin Σ m_i |d_i|²` subject to the constraint), checked with unequal masses
//! against an independent numeric minimiser (a Lagrange-Newton KKT solve with
//! numeric gradients, or a brute-force search over planes and lines) and
//! against random feasible perturbations. Volume moves along the mass-weighted
//! gradient to the exact rest volume: the minimal displacement to first order.

mod common;

use common::{
    Rng, Scalar, TestResult, add_all, angle_at, kkt_minimum, max_diff, numeric_gradient, positions,
    project_unweighted, still_world, tetra_volume, weighted_cost,
};
use quiver_physics::{DVec3, ParticleId, World};

const DT: f64 = 1.0 / 60.0;

/// Runs one projection of the constraint `add` builds; returns the result.
fn project_once(
    p: &[DVec3],
    masses: &[f64],
    add: impl FnOnce(&mut World, &[ParticleId]) -> TestResult,
) -> Result<Vec<DVec3>, Box<dyn std::error::Error>> {
    let mut world = still_world(DT);
    let ids = add_all(&mut world, p, masses);
    add(&mut world, &ids)?;
    world.relax(1);
    Ok(positions(&world))
}

/// No feasible point near `x` (random perturbations projected back onto
/// `c = 0`) has a lower weighted cost than `x`.
fn assert_no_cheaper_neighbour(c: Scalar, p: &[DVec3], masses: &[f64], x: &[DVec3], what: &str) {
    let mut rng = Rng::new(7);
    let movable: Vec<bool> = masses.iter().map(|&m| m > 0.0).collect();
    let best = weighted_cost(p, x, masses);
    for scale in [1.0e-2, 1.0e-3, 1.0e-4] {
        for _ in 0..100 {
            let y: Vec<DVec3> = x
                .iter()
                .zip(&movable)
                .map(|(xi, m)| if *m { *xi + rng.vec(scale) } else { *xi })
                .collect();
            let y = project_unweighted(c, &y, &movable);
            assert!(c(&y).abs() < 1.0e-11, "{what}: projection back failed");
            let cost = weighted_cost(p, &y, masses);
            assert!(
                cost >= best * (1.0 - 1.0e-9),
                "{what}: a feasible neighbour costs {cost} < {best}"
            );
        }
    }
}

fn distance_between(x: &[DVec3]) -> f64 {
    (x[0] - x[1]).length()
}

#[test]
fn pair_projections_match_the_kkt_minimum() -> TestResult {
    let masses = [1.0, 4.0];
    let cases: [(&str, [DVec3; 2]); 3] = [
        (
            "distance",
            [DVec3::new(0.1, 0.2, -0.3), DVec3::new(1.9, 0.7, 0.4)],
        ),
        (
            "min_distance",
            [DVec3::new(0.1, 0.2, -0.3), DVec3::new(0.4, 0.1, -0.1)],
        ),
        (
            "max_distance",
            [DVec3::new(0.1, 0.2, -0.3), DVec3::new(1.9, 0.7, 0.4)],
        ),
    ];
    for (name, p) in cases {
        let x = project_once(&p, &masses, |w, ids| {
            match name {
                "distance" => w.add_distance(ids[0], ids[1], Some(1.0))?,
                "min_distance" => w.add_min_distance(ids[0], ids[1], Some(1.0))?,
                _ => w.add_max_distance(ids[0], ids[1], Some(1.0))?,
            };
            Ok(())
        })?;
        let c = |x: &[DVec3]| distance_between(x) - 1.0;
        let reference = kkt_minimum(&c, &p, &masses);
        assert!(
            max_diff(&x, &reference) < 1.0e-9,
            "{name}: engine {x:?} vs minimiser {reference:?}"
        );
        // The KKT conditions directly: momentum kept, both moves along the rod.
        let (da, db) = (x[0] - p[0], x[1] - p[1]);
        assert!(
            (da * masses[0] + db * masses[1]).length() < 1.0e-14,
            "{name}"
        );
        let axis = (x[0] - x[1]).normalize();
        assert!(da.cross(axis).length() < 1.0e-14, "{name}: d_a off the rod");
        assert!((db.length() / da.length() - masses[0] / masses[1]).abs() < 1.0e-12);
        assert_no_cheaper_neighbour(&c, &p, &masses, &x, name);
    }
    Ok(())
}

#[test]
fn plane_projection_is_the_orthogonal_one() -> TestResult {
    let (q, n, r) = (DVec3::new(0.0, 0.5, 0.0), DVec3::new(0.3, 1.0, -0.2), 0.1);
    let p = [DVec3::new(0.3, -0.4, 0.2)];
    let mut world = still_world(DT);
    let ids = world.add_particle(quiver_physics::ParticleDesc::new(p[0], 2.5).with_radius(r))?;
    world.add_plane(q, n, Some(&[ids]))?;
    world.relax(1);
    let x = positions(&world);
    let unit = n.normalize();
    let c = |x: &[DVec3]| (x[0] - q).dot(unit) - r;
    let reference = kkt_minimum(&c, &p, &[2.5]);
    assert!(max_diff(&x, &reference) < 1.0e-9, "{x:?} vs {reference:?}");
    assert!((x[0] - p[0]).cross(unit).length() < 1.0e-14, "move along n");
    assert!(c(&x).abs() < 1.0e-14, "on the plane, radius away");
    Ok(())
}

#[test]
fn pin_moves_to_its_target_whatever_the_mass() -> TestResult {
    for mass in [1.0e-3, 1.0, 1.0e6] {
        let target = DVec3::new(1.0, 2.0, 3.0);
        let x = project_once(&[DVec3::new(0.5, -1.0, 2.0)], &[mass], |w, ids| {
            w.add_pin(ids[0], Some(target))?;
            Ok(())
        })?;
        assert_eq!(x[0], target, "mass {mass}");
    }
    Ok(())
}

#[test]
fn angle_projection_matches_the_kkt_minimum() -> TestResult {
    let masses = [1.0, 2.5, 0.7];
    let (min, max) = (20f64.to_radians(), 100f64.to_radians());
    // One configuration above the range, one below, one far above.
    let cases = [(120f64, 0.1), (10.0, -0.2), (165.0, 0.3)];
    for (degrees, lift) in cases {
        let theta = degrees.to_radians();
        let p = [
            DVec3::new(1.2, 0.0, 0.0),
            DVec3::new(0.05, -0.1, 0.0),
            DVec3::new(0.8 * theta.cos(), 0.8 * theta.sin(), lift),
        ];
        let bound = if angle_at(p[0], p[1], p[2]) > max {
            max
        } else {
            min
        };
        let x = project_once(&p, &masses, |w, ids| {
            w.add_angle(ids[0], ids[1], ids[2], min, max)?;
            Ok(())
        })?;
        let c = |x: &[DVec3]| angle_at(x[0], x[1], x[2]) - bound;
        assert!(c(&x).abs() < 1.0e-9, "{degrees}°: angle left at {}", c(&x));
        let reference = kkt_minimum(&c, &p, &masses);
        let (engine, minimum) = (
            weighted_cost(&p, &x, &masses),
            weighted_cost(&p, &reference, &masses),
        );
        assert!(
            engine <= minimum * (1.0 + 1.0e-9),
            "{degrees}°: engine cost {engine} above the minimum {minimum}"
        );
        let moved = max_diff(&x, &p);
        let gap = max_diff(&x, &reference);
        assert!(
            gap < 1.0e-5 * moved,
            "{degrees}°: engine differs from the minimiser by {gap} (moves {moved})"
        );
        let momentum: DVec3 = (0..3).map(|i| (x[i] - p[i]) * masses[i]).sum();
        assert!(
            momentum.length() < 1.0e-12,
            "{degrees}°: momentum {momentum:?}"
        );
        assert_no_cheaper_neighbour(&c, &p, &masses, &x, "angle");
    }
    Ok(())
}

/// Minimum over unit `axis` of `cost(axis)`: a Fibonacci-sphere scan, then a
/// shrinking random search around the best sample.
fn brute_minimum(cost: &dyn Fn(DVec3) -> f64) -> (DVec3, f64) {
    let samples = 20_000;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut best = (DVec3::Y, f64::INFINITY);
    for k in 0..samples {
        let y = 1.0 - 2.0 * (k as f64 + 0.5) / samples as f64;
        let r = (1.0 - y * y).sqrt();
        let phi = golden * k as f64;
        let axis = DVec3::new(r * phi.cos(), y, r * phi.sin());
        let value = cost(axis);
        if value < best.1 {
            best = (axis, value);
        }
    }
    let mut rng = Rng::new(11);
    let mut step = 0.05;
    while step > 1.0e-10 {
        for _ in 0..200 {
            let axis = (best.0 + rng.vec(step)).normalize();
            let value = cost(axis);
            if value < best.1 {
                best = (axis, value);
            }
        }
        step *= 0.5;
    }
    best
}

/// Mass-weighted centroid: for a fixed plane normal or line direction the best
/// offset is this (a one-dimensional least-squares problem).
fn centroid(p: &[DVec3], masses: &[f64]) -> DVec3 {
    let total: f64 = masses.iter().sum();
    p.iter().zip(masses).map(|(x, m)| *x * *m).sum::<DVec3>() / total
}

fn scattered(count: usize, flatness: DVec3, seed: u64) -> (Vec<DVec3>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let p = (0..count).map(|_| rng.vec(1.0) * flatness).collect();
    let m = (0..count).map(|_| rng.range(0.2, 5.0)).collect();
    (p, m)
}

#[test]
fn coplanar_projection_is_the_weighted_least_squares_plane() -> TestResult {
    let (p, masses) = scattered(7, DVec3::new(1.0, 0.3, 1.0), 3);
    let x = project_once(&p, &masses, |w, ids| {
        w.add_coplanar(ids)?;
        Ok(())
    })?;
    let c = centroid(&p, &masses);
    let cost_of = |n: DVec3| -> f64 {
        p.iter()
            .zip(&masses)
            .map(|(q, m)| m * (*q - c).dot(n).powi(2))
            .sum()
    };
    let (normal, minimum) = brute_minimum(&cost_of);
    let engine = weighted_cost(&p, &x, &masses);
    assert!(
        (engine - minimum).abs() <= 1.0e-9 * minimum,
        "engine cost {engine} vs brute-force minimum {minimum}"
    );
    // Every particle moved straight onto that plane.
    for (q, y) in p.iter().zip(&x) {
        assert!((*y - *q).cross(normal).length() < 1.0e-6, "off-normal move");
        assert!((*y - c).dot(normal).abs() < 1.0e-6, "not on the plane");
    }
    Ok(())
}

#[test]
fn coplanar_four_points_match_the_kkt_minimum() -> TestResult {
    let (p, masses) = scattered(4, DVec3::new(1.0, 0.4, 1.0), 5);
    let x = project_once(&p, &masses, |w, ids| {
        w.add_coplanar(ids)?;
        Ok(())
    })?;
    // Four points are coplanar exactly when their tetrahedron has no volume.
    let c = |x: &[DVec3]| tetra_volume(x[0], x[1], x[2], x[3]);
    assert!(c(&x).abs() < 1.0e-14);
    let reference = kkt_minimum(&c, &p, &masses);
    assert!(max_diff(&x, &reference) < 1.0e-8, "{x:?} vs {reference:?}");
    assert_no_cheaper_neighbour(&c, &p, &masses, &x, "coplanar");
    Ok(())
}

#[test]
fn collinear_projection_is_the_weighted_least_squares_line() -> TestResult {
    let (p, masses) = scattered(6, DVec3::new(2.0, 0.3, 0.4), 9);
    let x = project_once(&p, &masses, |w, ids| {
        w.add_collinear(ids)?;
        Ok(())
    })?;
    let c = centroid(&p, &masses);
    let cost_of = |t: DVec3| -> f64 {
        p.iter()
            .zip(&masses)
            .map(|(q, m)| {
                let r = *q - c;
                m * (r - t * r.dot(t)).length_squared()
            })
            .sum()
    };
    let (direction, minimum) = brute_minimum(&cost_of);
    let engine = weighted_cost(&p, &x, &masses);
    assert!(
        (engine - minimum).abs() <= 1.0e-9 * minimum,
        "engine cost {engine} vs brute-force minimum {minimum}"
    );
    for (q, y) in p.iter().zip(&x) {
        assert!(
            (*y - *q).dot(direction).abs() < 1.0e-6,
            "move not perpendicular"
        );
        let r = *y - c;
        assert!(
            (r - direction * r.dot(direction)).length() < 1.0e-6,
            "off the line"
        );
    }
    Ok(())
}

#[test]
fn volume_moves_along_the_weighted_gradient_to_the_rest_volume() -> TestResult {
    let p = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(1.0, 0.1, 0.0),
        DVec3::new(0.2, 1.1, 0.1),
        DVec3::new(0.1, 0.2, 0.9),
    ];
    let masses = [1.0, 3.0, 0.5, 7.0];
    let volume = tetra_volume(p[0], p[1], p[2], p[3]);
    let v = |x: &[DVec3]| tetra_volume(x[0], x[1], x[2], x[3]);
    let gradient = numeric_gradient(&v, &p);
    // (target, how far above the minimal displacement's cost the result may be)
    for (target, above) in [(1.01, 1.0e-3), (0.99, 1.0e-3), (3.0, 0.5), (0.4, 0.5)] {
        let target = volume * target;
        let x = project_once(&p, &masses, |w, ids| {
            w.add_volume(ids, &[], &[], Some(target))?;
            Ok(())
        })?;
        let after = v(&x);
        assert!((after - target).abs() < 1.0e-12 * target, "volume {after}");
        for i in 0..4 {
            let (d, along) = (x[i] - p[i], gradient[i] / masses[i]);
            assert!(
                d.cross(along).length() < 1.0e-9 * d.length() * along.length(),
                "particle {i} moved {d:?}, not along {along:?}"
            );
        }
        let momentum: DVec3 = (0..4).map(|i| (x[i] - p[i]) * masses[i]).sum();
        let moved: f64 = (0..4).map(|i| (x[i] - p[i]).length() * masses[i]).sum();
        assert!(
            momentum.length() < 1.0e-14 * moved.max(1.0),
            "momentum {momentum:?}"
        );
        let c = |x: &[DVec3]| v(x) - target;
        let best = weighted_cost(&p, &kkt_minimum(&c, &p, &masses), &masses);
        let cost = weighted_cost(&p, &x, &masses);
        assert!(
            cost >= best * (1.0 - 1.0e-9) && cost <= best * (1.0 + above),
            "cost {cost} against the minimum {best}"
        );
    }
    Ok(())
}

#[test]
fn volume_of_a_closed_mesh_is_restored_and_keeps_momentum() -> TestResult {
    // An octahedron, wound outwards.
    let p = [
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
    ];
    let tris = [
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    let masses = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let mut world = still_world(DT);
    let ids = add_all(&mut world, &p, &masses);
    let triangles: Vec<[ParticleId; 3]> = tris.iter().map(|t| t.map(|i| ids[i])).collect();
    let rest = 4.0 / 3.0 * 1.5;
    world.add_volume(&ids, &triangles, &[], Some(rest))?;
    world.relax(1);
    assert!(world.max_violation() < 1.0e-9);
    let x = positions(&world);
    let volume: f64 = tris
        .iter()
        .map(|t| x[t[0]].dot(x[t[1]].cross(x[t[2]])) / 6.0)
        .sum();
    assert!((volume - rest).abs() < 1.0e-12, "volume {volume}");
    let momentum: DVec3 = (0..6).map(|i| (x[i] - p[i]) * masses[i]).sum();
    assert!(momentum.length() < 1.0e-13, "momentum {momentum:?}");
    Ok(())
}
