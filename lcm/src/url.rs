//! `udpm://ADDR:PORT?ttl=N` provider URLs, with liblcm's defaults for what is left out.

use std::fmt;
use std::net::Ipv4Addr;

/// liblcm's default multicast group.
pub const DEFAULT_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 76, 67);
/// liblcm's default port.
pub const DEFAULT_PORT: u16 = 7667;
/// The URL the upstream Python deploy uses (`lcm_agent.py:10`); this project's default, so a
/// runner on another host works once a route exists (the bridge uses liblcm's ttl=0 default).
pub const PYTHON_DEPLOY_URL: &str = "udpm://239.255.76.67:7667?ttl=255";

/// A parsed `udpm://` URL.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UdpmUrl {
    pub group: Ipv4Addr,
    pub port: u16,
    /// Multicast TTL; 0 keeps traffic on this host (liblcm's default).
    pub ttl: u8,
    /// Requested SO_RCVBUF in bytes, if given (`recv_buf_size=`).
    pub recv_buf_size: Option<usize>,
}

impl Default for UdpmUrl {
    fn default() -> Self {
        UdpmUrl {
            group: DEFAULT_GROUP,
            port: DEFAULT_PORT,
            ttl: 0,
            recv_buf_size: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum UrlError {
    /// Not `udpm://` (memq://, file:// … are not implemented here).
    UnsupportedProvider(String),
    BadAddress(String),
    NotMulticast(Ipv4Addr),
    BadPort(String),
    BadOption(String),
}

impl fmt::Display for UrlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UrlError::UnsupportedProvider(p) => write!(
                f,
                "unsupported LCM provider {p:?}: only udpm:// is implemented"
            ),
            UrlError::BadAddress(a) => write!(f, "bad multicast address {a:?}"),
            UrlError::NotMulticast(a) => {
                write!(f, "{a} is not an IPv4 multicast address (224.0.0.0/4)")
            }
            UrlError::BadPort(p) => write!(f, "bad port {p:?}"),
            UrlError::BadOption(o) => write!(
                f,
                "bad URL option {o:?} (known: ttl=0..255, recv_buf_size=BYTES)"
            ),
        }
    }
}

impl std::error::Error for UrlError {}

impl UdpmUrl {
    /// Parses a URL. An empty address or port means liblcm's default; so does a missing `ttl`.
    pub fn parse(url: &str) -> Result<UdpmUrl, UrlError> {
        let rest = match url.split_once("://") {
            Some(("udpm", rest)) => rest,
            Some((provider, _)) => return Err(UrlError::UnsupportedProvider(provider.to_string())),
            None => return Err(UrlError::UnsupportedProvider(url.to_string())),
        };
        let (target, query) = match rest.split_once('?') {
            Some((t, q)) => (t, Some(q)),
            None => (rest, None),
        };
        let mut out = UdpmUrl::default();
        let (addr, port) = match target.rsplit_once(':') {
            Some((a, p)) => (a, Some(p)),
            None => (target, None),
        };
        if !addr.is_empty() {
            let group: Ipv4Addr = addr
                .parse()
                .map_err(|_| UrlError::BadAddress(addr.to_string()))?;
            if !group.is_multicast() {
                return Err(UrlError::NotMulticast(group));
            }
            out.group = group;
        }
        if let Some(p) = port {
            if !p.is_empty() {
                out.port = p
                    .parse()
                    .ok()
                    .filter(|&n| n != 0)
                    .ok_or_else(|| UrlError::BadPort(p.to_string()))?;
            }
        }
        for option in query
            .into_iter()
            .flat_map(|q| q.split('&'))
            .filter(|o| !o.is_empty())
        {
            let bad = || UrlError::BadOption(option.to_string());
            match option.split_once('=') {
                Some(("ttl", v)) => out.ttl = v.parse().map_err(|_| bad())?,
                Some(("recv_buf_size", v)) => {
                    out.recv_buf_size = Some(v.parse().map_err(|_| bad())?)
                }
                _ => return Err(bad()),
            }
        }
        Ok(out)
    }

    /// The URL to use when none is given: `$LCM_DEFAULT_URL` (as liblcm honours it), else the
    /// Python deploy's.
    pub fn from_env_or_default() -> Result<UdpmUrl, UrlError> {
        match std::env::var("LCM_DEFAULT_URL") {
            Ok(u) if !u.is_empty() => UdpmUrl::parse(&u),
            _ => UdpmUrl::parse(PYTHON_DEPLOY_URL),
        }
    }
}

impl fmt::Display for UdpmUrl {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "udpm://{}:{}?ttl={}", self.group, self.port, self.ttl)?;
        if let Some(n) = self.recv_buf_size {
            write!(f, "&recv_buf_size={n}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_liblcm() {
        assert_eq!(UdpmUrl::parse("udpm://").unwrap(), UdpmUrl::default());
        let u = UdpmUrl::parse("udpm://239.255.76.67:7667").unwrap();
        assert_eq!((u.group, u.port, u.ttl), (DEFAULT_GROUP, 7667, 0));
        let u = UdpmUrl::parse(PYTHON_DEPLOY_URL).unwrap();
        assert_eq!(u.ttl, 255);
        let u = UdpmUrl::parse("udpm://239.1.2.3:9000?ttl=1&recv_buf_size=2097152").unwrap();
        assert_eq!(
            (u.group, u.port, u.ttl, u.recv_buf_size),
            (Ipv4Addr::new(239, 1, 2, 3), 9000, 1, Some(2097152))
        );
        assert_eq!(UdpmUrl::parse(&u.to_string()).unwrap(), u);
    }

    #[test]
    fn rejects_bad_urls() {
        for bad in [
            "memq://",
            "239.255.76.67:7667",
            "udpm://10.0.0.1:7667",
            "udpm://239.255.76.300:7667",
            "udpm://239.255.76.67:0",
            "udpm://239.255.76.67:70000",
            "udpm://239.255.76.67:7667?ttl=256",
            "udpm://239.255.76.67:7667?ttl=-1",
            "udpm://239.255.76.67:7667?ttl",
            "udpm://239.255.76.67:7667?colour=red",
        ] {
            assert!(UdpmUrl::parse(bad).is_err(), "{bad}");
        }
    }
}
