//! LCM over UDP multicast, wire-compatible with liblcm's `udpm` provider.
//!
//! Publishing needs no bound socket; subscribing binds the group's port with SO_REUSEADDR +
//! SO_REUSEPORT (so it coexists with the bridge and other LCM processes on the host) and joins
//! the group. One instance owns one sequence counter, shared by LC02 and LC03, as liblcm does.

use crate::codec::LcmMessage;
use crate::datagram::{self, Datagram, SELF_TEST_CHANNEL, SELF_TEST_PAYLOAD};
use crate::reassembly::{Reassembler, ReassemblyLimits, ReassemblyStats};
use crate::url::UdpmUrl;
use socket2::{Domain, Protocol, SockAddr, Socket, Type};
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::time::{Duration, Instant};

/// Counters of what the receiver saw and dropped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReceiveStats {
    pub datagrams: u64,
    pub delivered: u64,
    pub self_tests: u64,
    /// Unknown magic, missing NUL, bad channel, inconsistent fragment header.
    pub malformed: u64,
    pub fragments: u64,
    /// Short messages on channels the filter does not want.
    pub unwanted: u64,
}

/// A message taken off the wire, borrowed until the next receive.
#[derive(Debug)]
pub struct Received<'a> {
    pub channel: &'a str,
    pub payload: &'a [u8],
    pub seqno: u32,
    pub source: SocketAddr,
    /// When the (last) datagram was read.
    pub received_at: Instant,
}

/// Where a completed message lives, decided inside the receive loop and borrowed after it.
enum Ready {
    Short {
        channel_len: usize,
        len: usize,
        seqno: u32,
    },
    Reassembled,
}

/// One LCM endpoint on a `udpm://` URL.
pub struct Lcm {
    url: UdpmUrl,
    destination: SocketAddr,
    send_socket: UdpSocket,
    recv_socket: Option<UdpSocket>,
    seqno: u32,
    send_buf: Vec<u8>,
    recv_buf: Vec<u8>,
    reassembler: Reassembler<SocketAddr>,
    filter: Option<Vec<String>>,
    stats: ReceiveStats,
    last_source: SocketAddr,
    recv_buffer_size: usize,
    deliver_self_test: bool,
}

/// SO_RCVBUF requested when the URL gives no `recv_buf_size`.
pub const DEFAULT_RECV_BUF_SIZE: usize = 2 << 20;

fn unspecified() -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 0))
}

impl Lcm {
    /// Opens the sending side (no subscription yet).
    pub fn new(url: UdpmUrl) -> io::Result<Lcm> {
        let sock = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
        sock.set_multicast_ttl_v4(u32::from(url.ttl))?;
        // liblcm keeps loopback on, so processes on the same host (the bridge) hear us.
        sock.set_multicast_loop_v4(true)?;
        Ok(Lcm {
            url,
            destination: SocketAddr::V4(SocketAddrV4::new(url.group, url.port)),
            send_socket: sock.into(),
            recv_socket: None,
            seqno: 0,
            send_buf: vec![0u8; datagram::MAX_DATAGRAM_LEN],
            recv_buf: Vec::new(),
            reassembler: Reassembler::new(ReassemblyLimits::default()),
            filter: None,
            stats: ReceiveStats::default(),
            last_source: unspecified(),
            recv_buffer_size: 0,
            deliver_self_test: false,
        })
    }

    /// The receive buffer the kernel granted (Linux reports twice the bytes usable); 0 before
    /// `subscribe`.
    pub fn recv_buffer_size(&self) -> usize {
        self.recv_buffer_size
    }

    /// Delivers `LCM_SELF_TEST` datagrams instead of skipping them (for `doctor`).
    pub fn set_deliver_self_test(&mut self, deliver: bool) {
        self.deliver_self_test = deliver;
    }

    pub fn url(&self) -> UdpmUrl {
        self.url
    }

    /// Sets the fragment-reassembly limits (drops any partial messages).
    pub fn set_reassembly_limits(&mut self, limits: ReassemblyLimits) {
        self.reassembler = Reassembler::new(limits);
    }

    /// Restricts delivery to these channels (`None`: everything). Unwanted fragmented messages
    /// are then dropped at fragment 0 without being reassembled.
    pub fn set_channel_filter(&mut self, channels: Option<&[&str]>) {
        self.filter = channels.map(|c| c.iter().map(|s| s.to_string()).collect());
    }

    /// Joins the group and binds its port, so `recv` can be used.
    pub fn subscribe(&mut self) -> io::Result<()> {
        if self.recv_socket.is_some() {
            return Ok(());
        }
        let sock = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
        sock.set_reuse_address(true)?;
        sock.set_reuse_port(true)?;
        // The kernel default (~208 kB) holds only three full LC03 fragments; a camera frame
        // burst would then push out bridge state. The kernel caps this at net.core.rmem_max.
        sock.set_recv_buffer_size(self.url.recv_buf_size.unwrap_or(DEFAULT_RECV_BUF_SIZE))?;
        self.recv_buffer_size = sock.recv_buffer_size().unwrap_or(0);
        sock.bind(&SockAddr::from(SocketAddrV4::new(
            Ipv4Addr::UNSPECIFIED,
            self.url.port,
        )))?;
        sock.join_multicast_v4(&self.url.group, &Ipv4Addr::UNSPECIFIED)?;
        sock.set_nonblocking(true)?;
        self.recv_socket = Some(sock.into());
        self.recv_buf = vec![0u8; 65_536];
        Ok(())
    }

    /// The next sequence number this instance will use.
    pub fn next_seqno(&self) -> u32 {
        self.seqno
    }

    /// Publishes raw payload bytes on `channel` (LC02, or LC03 fragments when too large).
    pub fn publish(&mut self, channel: &str, payload: &[u8]) -> io::Result<()> {
        let seqno = self.seqno;
        self.seqno = self.seqno.wrapping_add(1);
        let to_io = |e: datagram::BuildError| io::Error::new(io::ErrorKind::InvalidInput, e);
        if datagram::fits_short(channel, payload.len()) {
            let n = datagram::write_short(&mut self.send_buf, seqno, channel, payload)
                .map_err(to_io)?;
            self.send_socket
                .send_to(&self.send_buf[..n], self.destination)?;
        } else {
            let count = datagram::fragment_count(channel, payload.len()).map_err(to_io)?;
            for no in 0..count {
                let n = datagram::write_fragment(&mut self.send_buf, seqno, channel, payload, no)
                    .map_err(to_io)?;
                self.send_socket
                    .send_to(&self.send_buf[..n], self.destination)?;
            }
        }
        Ok(())
    }

    /// Builds the LC02 datagram that `publish` would send for a small message, taking this
    /// instance's next sequence number, without sending it: for senders that hold datagrams back
    /// (the virtual bridge's latency, loss and reordering) and release them with
    /// [`Lcm::send_datagram`], so the numbers are those of creation time, as on a real network.
    pub fn build_datagram(&mut self, channel: &str, payload: &[u8]) -> io::Result<Vec<u8>> {
        let to_io = |e: datagram::BuildError| io::Error::new(io::ErrorKind::InvalidInput, e);
        if !datagram::fits_short(channel, payload.len()) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "build_datagram: the message needs fragments; use publish",
            ));
        }
        let seqno = self.seqno;
        self.seqno = self.seqno.wrapping_add(1);
        let n =
            datagram::write_short(&mut self.send_buf, seqno, channel, payload).map_err(to_io)?;
        Ok(self.send_buf[..n].to_vec())
    }

    /// Sends one datagram made by [`Lcm::build_datagram`] to the group.
    pub fn send_datagram(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.send_socket.send_to(bytes, self.destination)?;
        Ok(())
    }

    /// Encodes and publishes a message (no allocation).
    pub fn publish_message<M: LcmMessage>(&mut self, channel: &str, msg: &M) -> io::Result<()> {
        let mut buf = [0u8; 1024];
        let n = msg
            .encode(&mut buf)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        self.publish(channel, &buf[..n])
    }

    /// Sends liblcm's self-test datagram (what a subscribing liblcm sends once).
    pub fn publish_self_test(&mut self) -> io::Result<()> {
        self.publish(SELF_TEST_CHANNEL, SELF_TEST_PAYLOAD)
    }

    pub fn stats(&self) -> ReceiveStats {
        self.stats
    }

    pub fn reassembly_stats(&self) -> ReassemblyStats {
        self.reassembler.stats()
    }

    fn wanted(filter: &Option<Vec<String>>, channel: &str) -> bool {
        match filter {
            None => true,
            Some(list) => list.iter().any(|c| c == channel),
        }
    }

    /// Waits until the receive socket is readable or `deadline` passes; true when readable.
    /// poll(2) rather than SO_RCVTIMEO, whose timeouts round up to scheduler ticks. With
    /// `poll_if_late`, a deadline already past still polls once with a zero timeout, so a late
    /// caller gets what is queued instead of nothing (once per receive call, so a flood of
    /// unwanted datagrams cannot hold a late caller).
    fn wait_readable(
        sock: &UdpSocket,
        deadline: Option<Instant>,
        poll_if_late: bool,
    ) -> io::Result<bool> {
        use rustix::event::{poll, PollFd, PollFlags, Timespec};
        loop {
            let timeout = match deadline {
                Some(d) => {
                    let left = d.saturating_duration_since(Instant::now());
                    if left.is_zero() && !poll_if_late {
                        return Ok(false);
                    }
                    Some(Timespec {
                        tv_sec: left.as_secs() as i64,
                        tv_nsec: i64::from(left.subsec_nanos()),
                    })
                }
                None => None,
            };
            let mut fds = [PollFd::new(sock, PollFlags::IN)];
            match poll(&mut fds, timeout.as_ref()) {
                Ok(0) => return Ok(false),
                Ok(_) => return Ok(true),
                Err(rustix::io::Errno::INTR) => continue,
                Err(e) => return Err(e.into()),
            }
        }
    }

    /// Waits for the next complete message until `deadline` (`None`: forever). Skips the
    /// self-test datagram, malformed datagrams and unwanted channels. `Ok(None)` on timeout.
    pub fn recv_until(&mut self, deadline: Option<Instant>) -> io::Result<Option<Received<'_>>> {
        if self.recv_socket.is_none() {
            return Err(io::Error::new(
                io::ErrorKind::NotConnected,
                "subscribe() first",
            ));
        }
        let mut first = true;
        let ready = loop {
            let Some(sock) = &self.recv_socket else {
                return Ok(None);
            };
            if !Self::wait_readable(sock, deadline, first)? {
                return Ok(None);
            }
            first = false;
            let (n, source) = match sock.recv_from(&mut self.recv_buf) {
                Ok(x) => x,
                // Readable but already drained (another reader on the socket): wait again.
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(e),
            };
            self.stats.datagrams += 1;
            self.last_source = source;
            match datagram::parse(&self.recv_buf[..n]) {
                Err(_) => self.stats.malformed += 1,
                Ok(Datagram::Short {
                    seqno,
                    channel,
                    payload,
                }) => {
                    if channel == SELF_TEST_CHANNEL && !self.deliver_self_test {
                        self.stats.self_tests += 1;
                    } else if channel == SELF_TEST_CHANNEL {
                        self.stats.self_tests += 1;
                        break Ready::Short {
                            channel_len: channel.len(),
                            len: payload.len(),
                            seqno,
                        };
                    } else if !Self::wanted(&self.filter, channel) {
                        self.stats.unwanted += 1;
                    } else {
                        break Ready::Short {
                            channel_len: channel.len(),
                            len: payload.len(),
                            seqno,
                        };
                    }
                }
                Ok(Datagram::Fragment(frag)) => {
                    self.stats.fragments += 1;
                    let filter = &self.filter;
                    if self
                        .reassembler
                        .push(source, &frag, Instant::now(), |c| Self::wanted(filter, c))
                        .is_some()
                    {
                        break Ready::Reassembled;
                    }
                }
            }
        };
        self.stats.delivered += 1;
        let received_at = Instant::now();
        let source = self.last_source;
        match ready {
            Ready::Short {
                channel_len,
                len,
                seqno,
            } => {
                let base = datagram::SHORT_HEADER_LEN;
                let channel =
                    std::str::from_utf8(&self.recv_buf[base..base + channel_len]).unwrap_or("");
                let start = base + channel_len + 1;
                Ok(Some(Received {
                    channel,
                    payload: &self.recv_buf[start..start + len],
                    seqno,
                    source,
                    received_at,
                }))
            }
            Ready::Reassembled => {
                let done = self.reassembler.last_completed();
                Ok(done.map(|(seqno, channel, payload)| Received {
                    channel,
                    payload,
                    seqno,
                    source,
                    received_at,
                }))
            }
        }
    }

    /// `recv_until` with a relative timeout.
    pub fn recv_timeout(&mut self, timeout: Duration) -> io::Result<Option<Received<'_>>> {
        self.recv_until(Some(Instant::now() + timeout))
    }
}
