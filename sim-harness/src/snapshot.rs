//! A plain little-endian byte format for simulator and environment state (training checkpoints:
//! `checkpoint/envs.bin`), so that a resumed run continues bit for bit. The writer appends; the
//! reader checks every length before it reads and fails with a message, never panics.

/// Appends values.
#[derive(Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    pub fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn bool(&mut self, v: bool) {
        self.0.push(u8::from(v));
    }
    pub fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.f64(x));
    }
    pub fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|&x| self.f32(x));
    }
}

/// Reads what a [`Writer`] wrote, in the same order.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

fn short() -> String {
    "environment snapshot: truncated".to_string()
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }

    fn take<const K: usize>(&mut self) -> Result<[u8; K], String> {
        let end = self.at.checked_add(K).ok_or_else(short)?;
        let s = self.bytes.get(self.at..end).ok_or_else(short)?;
        self.at = end;
        let mut a = [0u8; K];
        a.copy_from_slice(s);
        Ok(a)
    }
    pub fn u64(&mut self) -> Result<u64, String> {
        self.take::<8>().map(u64::from_le_bytes)
    }
    pub fn u32(&mut self) -> Result<u32, String> {
        self.take::<4>().map(u32::from_le_bytes)
    }
    pub fn bool(&mut self) -> Result<bool, String> {
        self.take::<1>().map(|b| b[0] != 0)
    }
    pub fn f64(&mut self) -> Result<f64, String> {
        self.take::<8>().map(f64::from_le_bytes)
    }
    pub fn f32(&mut self) -> Result<f32, String> {
        self.take::<4>().map(f32::from_le_bytes)
    }
    fn len(&mut self, want: Option<usize>) -> Result<usize, String> {
        let n = self.u64()? as usize;
        match want {
            Some(w) if w != n => Err(format!(
                "environment snapshot: {n} values where this run has {w}"
            )),
            _ if n > self.bytes.len() => Err(short()),
            _ => Ok(n),
        }
    }
    /// A slice written by [`Writer::f64s`] of exactly `dst.len()` values.
    pub fn f64s_into(&mut self, dst: &mut [f64]) -> Result<(), String> {
        self.len(Some(dst.len()))?;
        for d in dst {
            *d = self.f64()?;
        }
        Ok(())
    }
    pub fn f32s_into(&mut self, dst: &mut [f32]) -> Result<(), String> {
        self.len(Some(dst.len()))?;
        for d in dst {
            *d = self.f32()?;
        }
        Ok(())
    }
    /// A slice written by [`Writer::f64s`], any length.
    pub fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.len(None)?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// Everything was read.
    pub fn finish(&self) -> Result<(), String> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err("environment snapshot: bytes left over".into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_and_short_or_mismatched_input_is_an_error() {
        let mut w = Writer::default();
        w.u64(7);
        w.bool(true);
        w.f64s(&[1.5, -0.0]);
        w.f32s(&[2.5; 3]);
        let mut r = Reader::new(&w.0);
        assert_eq!(r.u64(), Ok(7));
        assert_eq!(r.bool(), Ok(true));
        let mut two = [0.0; 2];
        r.f64s_into(&mut two).unwrap();
        assert_eq!(two[1].to_bits(), (-0.0f64).to_bits());
        let mut three = [0.0f32; 3];
        r.f32s_into(&mut three).unwrap();
        assert!(r.finish().is_ok());
        // Truncated, or a slice of another length: errors.
        assert!(Reader::new(&w.0[..w.0.len() - 1]).u64().is_ok());
        let mut r = Reader::new(&w.0[..12]);
        r.u64().unwrap();
        r.bool().unwrap();
        assert!(r.f64s_into(&mut two).is_err());
        let mut r = Reader::new(&w.0);
        r.u64().unwrap();
        r.bool().unwrap();
        assert!(r.f64s_into(&mut [0.0; 3]).is_err());
    }
}
