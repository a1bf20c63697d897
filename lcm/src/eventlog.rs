//! LCM event logs in lcm-logger's format (big-endian):
//! `u32 0xEDA1DA01 | i64 eventnum | i64 utime | i32 channel_len | i32 data_len | channel | data`.
//!
//! The reader never trusts a length: negative or oversized lengths are errors, and data is read
//! through `Read::take`, so a forged huge length in a short file cannot allocate beyond the file.

use std::fmt;
use std::io::{self, Read, Write};

pub const EVENT_MAGIC: u32 = 0xEDA1_DA01;
/// Event header bytes before the channel.
pub const EVENT_HEADER_LEN: usize = 28;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LogLimits {
    pub max_channel_len: usize,
    pub max_data_len: usize,
}

impl Default for LogLimits {
    /// liblcm's eventlog rejects channels of 1000 bytes or more; 64 MiB holds any camera frame.
    fn default() -> Self {
        LogLimits {
            max_channel_len: 999,
            max_data_len: 64 << 20,
        }
    }
}

#[derive(Debug)]
pub enum LogError {
    Io(io::Error),
    BadMagic(u32),
    BadChannelLen(i32),
    BadDataLen(i32),
    ChannelNotUtf8,
    /// The file ends inside an event (a logger killed mid-write leaves this).
    Truncated,
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LogError::Io(e) => write!(f, "I/O error: {e}"),
            LogError::BadMagic(m) => {
                write!(f, "bad event magic {m:#010x} (not an LCM log, or corrupt)")
            }
            LogError::BadChannelLen(n) => write!(f, "bad channel length {n}"),
            LogError::BadDataLen(n) => write!(f, "bad data length {n}"),
            LogError::ChannelNotUtf8 => write!(f, "channel name is not UTF-8"),
            LogError::Truncated => write!(f, "log ends in the middle of an event"),
        }
    }
}

impl std::error::Error for LogError {}

impl From<io::Error> for LogError {
    fn from(e: io::Error) -> Self {
        if e.kind() == io::ErrorKind::UnexpectedEof {
            LogError::Truncated
        } else {
            LogError::Io(e)
        }
    }
}

/// One logged message.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LogEvent {
    pub eventnum: i64,
    /// Receive time, µs since the Unix epoch.
    pub utime: i64,
    pub channel: String,
    pub data: Vec<u8>,
}

/// Reads events one at a time.
pub struct LogReader<R> {
    inner: R,
    limits: LogLimits,
}

impl<R: Read> LogReader<R> {
    pub fn new(inner: R) -> Self {
        LogReader {
            inner,
            limits: LogLimits::default(),
        }
    }

    pub fn with_limits(inner: R, limits: LogLimits) -> Self {
        LogReader { inner, limits }
    }

    /// Fills `event` with the next event, reusing its buffers. `Ok(false)` at a clean end of file.
    pub fn read_into(&mut self, event: &mut LogEvent) -> Result<bool, LogError> {
        let mut header = [0u8; EVENT_HEADER_LEN];
        // Distinguish a clean EOF (no byte of a new event) from a truncated header.
        let mut got = 0;
        while got < header.len() {
            match self.inner.read(&mut header[got..]) {
                Ok(0) if got == 0 => return Ok(false),
                Ok(0) => return Err(LogError::Truncated),
                Ok(n) => got += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
        let u32_at =
            |i: usize| u32::from_be_bytes([header[i], header[i + 1], header[i + 2], header[i + 3]]);
        let i64_at = |i: usize| i64::from_be_bytes(header[i..i + 8].try_into().unwrap_or([0; 8]));
        let magic = u32_at(0);
        if magic != EVENT_MAGIC {
            return Err(LogError::BadMagic(magic));
        }
        let channel_len = u32_at(20) as i32;
        let data_len = u32_at(24) as i32;
        if channel_len <= 0 || channel_len as usize > self.limits.max_channel_len {
            return Err(LogError::BadChannelLen(channel_len));
        }
        if data_len < 0 || data_len as usize > self.limits.max_data_len {
            return Err(LogError::BadDataLen(data_len));
        }
        event.eventnum = i64_at(4);
        event.utime = i64_at(12);
        let mut channel = std::mem::take(&mut event.channel).into_bytes();
        read_exact_bounded(&mut self.inner, &mut channel, channel_len as usize)?;
        event.channel = String::from_utf8(channel).map_err(|_| LogError::ChannelNotUtf8)?;
        read_exact_bounded(&mut self.inner, &mut event.data, data_len as usize)?;
        Ok(true)
    }

    /// The next event, or `None` at a clean end of file.
    pub fn next_event(&mut self) -> Result<Option<LogEvent>, LogError> {
        let mut e = LogEvent::default();
        Ok(if self.read_into(&mut e)? {
            Some(e)
        } else {
            None
        })
    }
}

impl<R: Read> Iterator for LogReader<R> {
    type Item = Result<LogEvent, LogError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_event().transpose()
    }
}

/// Reads exactly `len` bytes into `buf` without reserving `len` up front.
fn read_exact_bounded<R: Read>(r: &mut R, buf: &mut Vec<u8>, len: usize) -> Result<(), LogError> {
    buf.clear();
    let got = r.by_ref().take(len as u64).read_to_end(buf)?;
    if got != len {
        return Err(LogError::Truncated);
    }
    Ok(())
}

/// Writes events with consecutive event numbers from 0, as lcm-logger does.
pub struct LogWriter<W> {
    inner: W,
    next_eventnum: i64,
}

impl<W: Write> LogWriter<W> {
    pub fn new(inner: W) -> Self {
        LogWriter {
            inner,
            next_eventnum: 0,
        }
    }

    pub fn write_event(&mut self, utime: i64, channel: &str, data: &[u8]) -> io::Result<()> {
        if channel.is_empty() || channel.len() > LogLimits::default().max_channel_len {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "bad channel length",
            ));
        }
        let data_len = i32::try_from(data.len())
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "event data over 2 GiB"))?;
        let mut header = [0u8; EVENT_HEADER_LEN];
        header[0..4].copy_from_slice(&EVENT_MAGIC.to_be_bytes());
        header[4..12].copy_from_slice(&self.next_eventnum.to_be_bytes());
        header[12..20].copy_from_slice(&utime.to_be_bytes());
        header[20..24].copy_from_slice(&(channel.len() as i32).to_be_bytes());
        header[24..28].copy_from_slice(&data_len.to_be_bytes());
        self.inner.write_all(&header)?;
        self.inner.write_all(channel.as_bytes())?;
        self.inner.write_all(data)?;
        self.next_eventnum += 1;
        Ok(())
    }

    pub fn events_written(&self) -> i64 {
        self.next_eventnum
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }

    pub fn into_inner(self) -> W {
        self.inner
    }
}

/// Microseconds since the Unix epoch (lcm-logger's timestamps).
pub fn now_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as i64)
        .unwrap_or(0)
}
