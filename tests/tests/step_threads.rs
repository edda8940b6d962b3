//! The physics step walks the broad phase's pairs and finds static contacts
//! in ranges on the rayon pool once a world has enough colliding particles,
//! sweeps a collider's contacts in ranges once it has enough of them (and
//! integrates in chunks once it has many more particles), its results joined
//! in a fixed order: the world must be bit-identical after any number of
//! steps, whatever the thread count.

use quiver_physics::DVec3;
use quiver_server::core::ServerConfig;
use quiver_tests::crowd::Crowd;

/// Every particle's position and previous position, as bits, after
/// `settle` ticks of a `playground` crowd of `players` on `threads` threads.
fn world_bits(players: usize, settle: usize, threads: usize) -> Vec<[u64; 6]> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let crowd = Crowd::new("playground", players, ServerConfig::default(), settle);
        let particles = crowd.server.world().particles();
        let bits = |p: DVec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        (particles
            .positions()
            .iter()
            .zip(particles.previous_positions()))
        .map(|(&p, &q)| {
            let ([a, b, c], [d, e, f]) = (bits(p), bits(q));
            [a, b, c, d, e, f]
        })
        .collect()
    })
}

#[test]
fn a_crowd_steps_to_the_same_bits_on_any_thread_count() {
    // 900 avatars on the ground and the scene's spheres: past the
    // thresholds of the broad phase's parallel walk and of the ground
    // contacts' parallel sweep, so their ranges run on the pool's threads.
    let one = world_bits(900, 40, 1);
    assert!(one.len() > 900, "{} particles", one.len());
    for threads in [2, 3] {
        let many = world_bits(900, 40, threads);
        assert_eq!(one.len(), many.len(), "{threads} threads");
        let first_difference = one.iter().zip(&many).position(|(a, b)| a != b);
        assert_eq!(first_difference, None, "{threads} threads");
    }
}
