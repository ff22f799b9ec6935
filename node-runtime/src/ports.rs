//! Free local ports for the listeners of processes started on one machine (the coordinator's
//! spawned nodes, the benchmarks, the tests).
//!
//! A port from `bind(:0)` lies in the kernel's ephemeral range, the range it also takes the
//! local ports of outgoing connections from: between picking it and the listener binding
//! it, another process's `connect` can take it ("Address already in use"). So ports are
//! picked below that range, starting at a point that differs per process and moving on per
//! call, and each is checked free for TCP and UDP (QUIC listens on UDP).

use std::net::{Ipv4Addr, SocketAddrV4, TcpListener, UdpSocket};
use std::sync::atomic::{AtomicU32, Ordering};

/// The lowest port handed out.
pub const FIRST_PORT: u16 = 12_000;

/// The kernel's ephemeral range (Linux: `/proc/sys/net/ipv4/ip_local_port_range`; IANA's
/// 49152–65535 elsewhere).
pub fn ephemeral_range() -> (u16, u16) {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|t| {
            let mut it = t.split_whitespace().map(|w| w.parse::<u16>().ok());
            Some((it.next()??, it.next()??))
        })
        .unwrap_or((49_152, 65_535))
}

/// A port on 127.0.0.1 that is free for TCP and UDP now and outside the ephemeral range
/// (falls back to a kernel-chosen one where that range leaves too little room below it).
pub fn free_local_port() -> std::io::Result<u16> {
    static CALLS: AtomicU32 = AtomicU32::new(0);
    let (eph_lo, _) = ephemeral_range();
    if eph_lo < FIRST_PORT + 1000 {
        return Ok(TcpListener::bind("127.0.0.1:0")?.local_addr()?.port());
    }
    let span = u32::from(eph_lo - FIRST_PORT);
    // one start per process (calls then walk on from it, so a process never gets a port
    // twice while fewer than `span` have been handed out)
    static START: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    let start = *START.get_or_init(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        std::process::id().wrapping_mul(7919) ^ nanos
    });
    for _ in 0..span {
        let k = CALLS.fetch_add(1, Ordering::Relaxed);
        let port = FIRST_PORT + (start.wrapping_add(k) % span) as u16;
        let addr = SocketAddrV4::new(Ipv4Addr::LOCALHOST, port);
        if TcpListener::bind(addr).is_ok() && UdpSocket::bind(addr).is_ok() {
            return Ok(port);
        }
    }
    Err(std::io::Error::new(
        std::io::ErrorKind::AddrInUse,
        format!("no free port in {FIRST_PORT}..{eph_lo}"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ports_are_distinct_free_and_below_the_ephemeral_range() {
        let (lo, hi) = ephemeral_range();
        assert!(lo <= hi, "{lo}..{hi}");
        let ports: Vec<u16> = (0..50)
            .map(|_| free_local_port().expect("a port"))
            .collect();
        let distinct: std::collections::BTreeSet<_> = ports.iter().collect();
        assert_eq!(distinct.len(), ports.len(), "{ports:?}");
        for p in &ports {
            if lo >= FIRST_PORT + 1000 {
                assert!(
                    (FIRST_PORT..lo).contains(p),
                    "{p} outside {FIRST_PORT}..{lo}"
                );
            }
            TcpListener::bind(("127.0.0.1", *p)).expect("still free");
        }
    }
}
