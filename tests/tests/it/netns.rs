//! Network namespaces joined by veth links, created and removed by a test (needs
//! CAP_NET_ADMIN; [`Netns::available`] says why not, for a clear skip).

use std::process::Command;

/// Runs `ip ARGS`, returning its stderr on failure.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Namespaces `<tag><i>` and the veth links between them; all removed on drop.
pub struct Netns {
    pub names: Vec<String>,
    /// (namespace index, device) of each link end, for cutting and restoring.
    ends: Vec<(usize, String)>,
}

impl Netns {
    /// `None` when this process may not create namespaces, with the reason.
    pub fn available() -> Result<(), String> {
        static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        let probe = format!("ppcprobe{}x{n}", std::process::id());
        ip(&["netns", "add", &probe])?;
        ip(&["netns", "del", &probe])
    }

    /// `n` namespaces with loopback up.
    pub fn new(tag: &str, n: usize) -> Result<Netns, String> {
        let mut ns = Netns {
            names: Vec::new(),
            ends: Vec::new(),
        };
        for i in 0..n {
            let name = format!("{tag}{}x{i}", std::process::id());
            ip(&["netns", "add", &name])?;
            ns.names.push(name.clone());
            ip(&["-n", &name, "link", "set", "lo", "up"])?;
        }
        Ok(ns)
    }

    /// A veth link between namespaces `a` and `b`, addressed `<a_ip>/24` and `<b_ip>/24`.
    pub fn link(&mut self, a: usize, a_ip: &str, b: usize, b_ip: &str) -> Result<(), String> {
        let k = self.ends.len() / 2;
        let id = std::process::id() % 100_000;
        let (da, db) = (format!("v{id}a{k}"), format!("v{id}b{k}"));
        ip(&["link", "add", &da, "type", "veth", "peer", "name", &db])?;
        for (dev, ns, addr) in [(&da, a, a_ip), (&db, b, b_ip)] {
            ip(&["link", "set", dev, "netns", &self.names[ns]])?;
            ip(&[
                "-n",
                &self.names[ns],
                "addr",
                "add",
                &format!("{addr}/24"),
                "dev",
                dev,
            ])?;
            ip(&["-n", &self.names[ns], "link", "set", dev, "up"])?;
        }
        self.ends.push((a, da));
        self.ends.push((b, db));
        Ok(())
    }

    /// Takes link `k` down (both ends) or up again.
    pub fn set_link(&self, k: usize, up: bool) -> Result<(), String> {
        for (ns, dev) in &self.ends[2 * k..2 * k + 2] {
            ip(&[
                "-n",
                &self.names[*ns],
                "link",
                "set",
                dev,
                if up { "up" } else { "down" },
            ])?;
        }
        Ok(())
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = ip(&["netns", "del", n]);
        }
    }
}
