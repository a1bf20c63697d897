//! LCM UDP-multicast datagrams (`udp-multicast-protocol.md`): LC02 short messages and LC03
//! fragments. Parsing borrows from the datagram and trusts no size beyond the datagram's length;
//! building writes into a caller's buffer. `no_std`, no allocation, no panics.

use core::fmt;

/// "LC02": a whole message in one datagram.
pub const MAGIC_SHORT: u32 = 0x4c43_3032;
/// "LC03": one fragment of a larger message.
pub const MAGIC_FRAGMENT: u32 = 0x4c43_3033;
/// LCM limits channel names to 63 bytes (`LCM_MAX_CHANNEL_NAME_LENGTH`).
pub const MAX_CHANNEL_LEN: usize = 63;
/// LC02 header: magic + seqno.
pub const SHORT_HEADER_LEN: usize = 8;
/// LC03 header: magic, seqno, msg_size, fragment_offset, fragment_no, fragments_in_msg.
pub const FRAGMENT_HEADER_LEN: usize = 20;
/// Largest channel+NUL+payload that liblcm (Linux) still sends as one LC02 datagram.
pub const MAX_SHORT_BODY: usize = 65_499;
/// Largest data+channel part of one LC03 fragment (20 + 65487 = 65507, the IPv4 UDP maximum).
pub const MAX_FRAGMENT_BODY: usize = 65_487;
/// Largest UDP payload over IPv4.
pub const MAX_DATAGRAM_LEN: usize = 65_507;
/// The channel of the datagram a subscribing liblcm instance sends to test its own loopback.
pub const SELF_TEST_CHANNEL: &str = "LCM_SELF_TEST";
/// The payload of that datagram (no fingerprint).
pub const SELF_TEST_PAYLOAD: &[u8] = b"lcm self test";

/// Why a datagram was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatagramError {
    /// Shorter than its header.
    Truncated,
    /// Neither LC02 nor LC03.
    UnknownMagic(u32),
    /// No NUL terminating the channel name within the datagram.
    MissingNul,
    /// Channel name longer than 63 bytes, empty, or not UTF-8.
    BadChannel,
    /// LC03 header fields that contradict each other or the datagram length.
    InconsistentFragment,
}

impl fmt::Display for DatagramError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DatagramError::Truncated => write!(f, "datagram shorter than its header"),
            DatagramError::UnknownMagic(m) => write!(f, "unknown magic {m:#010x}"),
            DatagramError::MissingNul => write!(f, "channel name not NUL-terminated"),
            DatagramError::BadChannel => {
                write!(f, "channel name empty, over 63 bytes or not UTF-8")
            }
            DatagramError::InconsistentFragment => write!(f, "inconsistent LC03 fragment header"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for DatagramError {}

/// One LC03 fragment, borrowed from its datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fragment<'a> {
    pub seqno: u32,
    /// Total payload size of the message (channel not counted).
    pub msg_size: u32,
    /// Where `data` goes in the payload.
    pub offset: u32,
    pub fragment_no: u16,
    pub fragments_in_msg: u16,
    /// Only fragment 0 carries the channel.
    pub channel: Option<&'a str>,
    pub data: &'a [u8],
}

/// A parsed datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Datagram<'a> {
    Short {
        seqno: u32,
        channel: &'a str,
        payload: &'a [u8],
    },
    Fragment(Fragment<'a>),
}

fn be_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_be_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

fn be_u16(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_be_bytes(b.get(at..at + 2)?.try_into().ok()?))
}

/// Splits `body` at its first NUL into a validated channel name and the rest.
fn split_channel(body: &[u8]) -> Result<(&str, &[u8]), DatagramError> {
    // Look no further than 64 bytes: a longer name is invalid anyway, and this bounds the scan.
    let window = body
        .get(..body.len().min(MAX_CHANNEL_LEN + 1))
        .unwrap_or(&[]);
    let nul = match window.iter().position(|&b| b == 0) {
        Some(i) => i,
        None if body.len() > MAX_CHANNEL_LEN => return Err(DatagramError::BadChannel),
        None => return Err(DatagramError::MissingNul),
    };
    if nul == 0 {
        return Err(DatagramError::BadChannel);
    }
    let name = body.get(..nul).ok_or(DatagramError::MissingNul)?;
    let channel = core::str::from_utf8(name).map_err(|_| DatagramError::BadChannel)?;
    let rest = body.get(nul + 1..).unwrap_or(&[]);
    Ok((channel, rest))
}

/// Parses one UDP payload. Every size field is checked against the datagram's real length.
pub fn parse(datagram: &[u8]) -> Result<Datagram<'_>, DatagramError> {
    let magic = be_u32(datagram, 0).ok_or(DatagramError::Truncated)?;
    match magic {
        MAGIC_SHORT => {
            let seqno = be_u32(datagram, 4).ok_or(DatagramError::Truncated)?;
            let body = datagram.get(SHORT_HEADER_LEN..).unwrap_or(&[]);
            let (channel, payload) = split_channel(body)?;
            Ok(Datagram::Short {
                seqno,
                channel,
                payload,
            })
        }
        MAGIC_FRAGMENT => {
            if datagram.len() < FRAGMENT_HEADER_LEN {
                return Err(DatagramError::Truncated);
            }
            let field32 = |at| be_u32(datagram, at).ok_or(DatagramError::Truncated);
            let seqno = field32(4)?;
            let msg_size = field32(8)?;
            let offset = field32(12)?;
            let fragment_no = be_u16(datagram, 16).ok_or(DatagramError::Truncated)?;
            let fragments_in_msg = be_u16(datagram, 18).ok_or(DatagramError::Truncated)?;
            let body = datagram.get(FRAGMENT_HEADER_LEN..).unwrap_or(&[]);
            let (channel, data) = if fragment_no == 0 {
                let (c, d) = split_channel(body)?;
                (Some(c), d)
            } else {
                (None, body)
            };
            let end = u64::from(offset) + data.len() as u64;
            let consistent = fragments_in_msg >= 1
                && fragment_no < fragments_in_msg
                && (fragment_no != 0 || offset == 0)
                && end <= u64::from(msg_size)
                && !data.is_empty()
                // Every fragment carries at least one byte, so there cannot be more of them.
                && u32::from(fragments_in_msg) <= msg_size;
            if !consistent {
                return Err(DatagramError::InconsistentFragment);
            }
            Ok(Datagram::Fragment(Fragment {
                seqno,
                msg_size,
                offset,
                fragment_no,
                fragments_in_msg,
                channel,
                data,
            }))
        }
        other => Err(DatagramError::UnknownMagic(other)),
    }
}

/// Why a datagram could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildError {
    /// Channel empty, over 63 bytes, or containing a NUL.
    BadChannel,
    /// Output buffer too small.
    BufferTooSmall,
    /// Too large for LC02: use fragments.
    TooLargeForShort,
    /// Too large even for LC03 (u32 sizes / u16 fragment counts).
    TooLarge,
    /// Fragment number beyond the message's fragment count.
    NoSuchFragment,
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            BuildError::BadChannel => "channel name empty, over 63 bytes or containing NUL",
            BuildError::BufferTooSmall => "output buffer too small",
            BuildError::TooLargeForShort => "message too large for one LC02 datagram",
            BuildError::TooLarge => "message too large for LCM",
            BuildError::NoSuchFragment => "fragment number out of range",
        };
        f.write_str(s)
    }
}

#[cfg(feature = "std")]
impl std::error::Error for BuildError {}

fn check_channel(channel: &str) -> Result<(), BuildError> {
    if channel.is_empty() || channel.len() > MAX_CHANNEL_LEN || channel.as_bytes().contains(&0) {
        Err(BuildError::BadChannel)
    } else {
        Ok(())
    }
}

fn copy_into(out: &mut [u8], at: usize, bytes: &[u8]) -> Result<usize, BuildError> {
    let end = at
        .checked_add(bytes.len())
        .ok_or(BuildError::BufferTooSmall)?;
    out.get_mut(at..end)
        .ok_or(BuildError::BufferTooSmall)?
        .copy_from_slice(bytes);
    Ok(end)
}

/// True when liblcm would send this message as one LC02 datagram.
pub fn fits_short(channel: &str, payload_len: usize) -> bool {
    channel.len() + 1 + payload_len <= MAX_SHORT_BODY
}

/// Writes an LC02 datagram; returns its length.
pub fn write_short(
    out: &mut [u8],
    seqno: u32,
    channel: &str,
    payload: &[u8],
) -> Result<usize, BuildError> {
    check_channel(channel)?;
    if !fits_short(channel, payload.len()) {
        return Err(BuildError::TooLargeForShort);
    }
    let mut at = copy_into(out, 0, &MAGIC_SHORT.to_be_bytes())?;
    at = copy_into(out, at, &seqno.to_be_bytes())?;
    at = copy_into(out, at, channel.as_bytes())?;
    at = copy_into(out, at, &[0])?;
    copy_into(out, at, payload)
}

/// Number of LC03 fragments liblcm splits a message into: ceil((channel+1+size) / 65487).
pub fn fragment_count(channel: &str, payload_len: usize) -> Result<u16, BuildError> {
    check_channel(channel)?;
    let body = channel.len() + 1 + payload_len;
    let n = body.div_ceil(MAX_FRAGMENT_BODY);
    if payload_len > u32::MAX as usize || n > u16::MAX as usize {
        return Err(BuildError::TooLarge);
    }
    Ok(n as u16)
}

/// Payload range carried by fragment `fragment_no`, following liblcm: fragment 0 carries
/// 65487 − (channel+1) bytes, later ones up to 65487 each.
pub fn fragment_range(
    channel: &str,
    payload_len: usize,
    fragment_no: u16,
) -> Result<(usize, usize), BuildError> {
    let n = fragment_count(channel, payload_len)?;
    if fragment_no >= n {
        return Err(BuildError::NoSuchFragment);
    }
    let first = MAX_FRAGMENT_BODY - (channel.len() + 1);
    let start = if fragment_no == 0 {
        0
    } else {
        first + (fragment_no as usize - 1) * MAX_FRAGMENT_BODY
    };
    let cap = if fragment_no == 0 {
        first
    } else {
        MAX_FRAGMENT_BODY
    };
    let end = payload_len.min(start + cap);
    Ok((start.min(payload_len), end))
}

/// Writes LC03 fragment `fragment_no` of `payload`; returns the datagram length.
pub fn write_fragment(
    out: &mut [u8],
    seqno: u32,
    channel: &str,
    payload: &[u8],
    fragment_no: u16,
) -> Result<usize, BuildError> {
    let n = fragment_count(channel, payload.len())?;
    let (start, end) = fragment_range(channel, payload.len(), fragment_no)?;
    let data = payload.get(start..end).ok_or(BuildError::NoSuchFragment)?;
    let mut at = copy_into(out, 0, &MAGIC_FRAGMENT.to_be_bytes())?;
    at = copy_into(out, at, &seqno.to_be_bytes())?;
    at = copy_into(out, at, &(payload.len() as u32).to_be_bytes())?;
    at = copy_into(out, at, &(start as u32).to_be_bytes())?;
    at = copy_into(out, at, &fragment_no.to_be_bytes())?;
    at = copy_into(out, at, &n.to_be_bytes())?;
    if fragment_no == 0 {
        at = copy_into(out, at, channel.as_bytes())?;
        at = copy_into(out, at, &[0])?;
    }
    copy_into(out, at, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fragment_split_matches_liblcm_threshold_probe() {
        // lcm/README.md: a 65,495-byte payload on "edge" went as two fragments, 65,482 + 13 bytes.
        assert!(fits_short("edge", 65_494));
        assert!(!fits_short("edge", 65_495));
        assert_eq!(fragment_count("edge", 65_495), Ok(2));
        assert_eq!(fragment_range("edge", 65_495, 0), Ok((0, 65_482)));
        assert_eq!(fragment_range("edge", 65_495, 1), Ok((65_482, 65_495)));
        assert_eq!(
            fragment_range("edge", 65_495, 2),
            Err(BuildError::NoSuchFragment)
        );
    }

    #[test]
    fn short_round_trip_and_rejections() {
        let mut buf = [0u8; 64];
        let n = write_short(&mut buf, 7, "abc", b"xyz").unwrap();
        assert_eq!(
            parse(&buf[..n]),
            Ok(Datagram::Short {
                seqno: 7,
                channel: "abc",
                payload: b"xyz"
            })
        );
        assert_eq!(parse(&buf[..3]), Err(DatagramError::Truncated));
        assert_eq!(parse(&buf[..11]), Err(DatagramError::MissingNul));
        assert_eq!(
            write_short(&mut buf, 0, "", b""),
            Err(BuildError::BadChannel)
        );
        assert_eq!(
            write_short(&mut buf[..10], 0, "abc", b"xyz"),
            Err(BuildError::BufferTooSmall)
        );
        let long = [b'a'; 64];
        let mut d = [0u8; 80];
        d[..4].copy_from_slice(&MAGIC_SHORT.to_be_bytes());
        d[8..72].copy_from_slice(&long);
        assert_eq!(parse(&d), Err(DatagramError::BadChannel));
        d[0] = b'X';
        assert!(matches!(parse(&d), Err(DatagramError::UnknownMagic(_))));
    }
}
