//! The snapshot path chooses and encodes each client's snapshot on the
//! server's threads: every client must be sent the same bytes, in the same
//! order, whatever the thread count.

use quiver_server::core::ServerConfig;
use quiver_tests::crowd::Crowd;

/// Every datagram of `ticks` ticks of a `playground` crowd on the server's
/// defaults, with the snapshot path on `threads` threads, as (client, bytes)
/// in the order queued.
fn datagrams(players: usize, ticks: usize, threads: usize) -> Vec<(u32, Vec<u8>)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| {
        let mut crowd = Crowd::new("playground", players, ServerConfig::default(), 30);
        let mut sent = Vec::new();
        for _ in 0..ticks {
            crowd.prepare();
            crowd.step_with(|client, bytes| sent.push((client, bytes.to_vec())));
        }
        sent
    })
}

#[test]
fn datagrams_are_bit_identical_for_any_thread_count() {
    let one = datagrams(64, 12, 1);
    assert!(
        one.len() >= 64 * 6,
        "every player gets a snapshot every second tick: {} datagrams",
        one.len()
    );
    for threads in [2, 5] {
        let many = datagrams(64, 12, threads);
        assert_eq!(one.len(), many.len(), "{threads} threads");
        let first_difference = one.iter().zip(&many).position(|(a, b)| a != b);
        assert_eq!(first_difference, None, "{threads} threads");
    }
}
