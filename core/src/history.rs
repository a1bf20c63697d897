//! Observation history: the last `F` frames of `N` values, oldest first, as one contiguous slice.
//!
//! A mirrored ring buffer: the storage holds every frame twice (`2F` slots, slot `i` and `i + F`
//! identical), so the `F` frames starting at the oldest are always contiguous. A push writes one
//! frame twice (2·N floats) instead of shifting the whole window (N·F floats per tick, 2100 for
//! WTW), and the network reads the window in place.

/// `F` frames of `N` values each.
#[derive(Clone, Debug)]
pub struct History<const N: usize, const F: usize> {
    /// Two identical copies of the ring, back to back.
    slots: [[[f32; N]; F]; 2],
    /// Slot of the oldest frame, in 0..F.
    oldest: usize,
}

impl<const N: usize, const F: usize> Default for History<N, F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const F: usize> History<N, F> {
    /// Values in the window.
    pub const LEN: usize = N * F;

    /// An all-zero history (the deploy's state right after reset).
    pub const fn new() -> Self {
        History {
            slots: [[[0.0; N]; F]; 2],
            oldest: 0,
        }
    }

    /// Zeroes every frame.
    pub fn reset(&mut self) {
        self.slots = [[[0.0; N]; F]; 2];
        self.oldest = 0;
    }

    /// Drops the oldest frame and appends `frame` as the newest.
    pub fn push(&mut self, frame: &[f32; N]) {
        if F == 0 {
            return;
        }
        let slot = self.oldest % F;
        self.slots[0][slot] = *frame;
        self.slots[1][slot] = *frame;
        self.oldest = (slot + 1) % F;
    }

    /// The whole window, oldest frame first: values `[0, N)` hold o_{t−F+1}, the last `N` hold o_t.
    pub fn window(&self) -> &[f32] {
        let flat = self.slots.as_flattened().as_flattened();
        let start = (self.oldest % F.max(1)) * N;
        flat.get(start..start + N * F).unwrap_or(&[])
    }

    /// Frame `k` of the window (0 = oldest).
    pub fn frame(&self, k: usize) -> Option<&[f32; N]> {
        if k >= F {
            return None;
        }
        let flat = self.slots.as_flattened();
        flat.get(self.oldest % F + k)
    }

    /// The stored frames (one copy of the ring, slot order) and the slot of the oldest: with
    /// [`History::from_slots`], a history saved and restored exactly (training checkpoints).
    pub fn slots(&self) -> (&[[f32; N]; F], usize) {
        (&self.slots[0], self.oldest)
    }

    /// The history whose ring holds `frames` with the oldest at slot `oldest` (taken mod F).
    pub fn from_slots(frames: &[[f32; N]; F], oldest: usize) -> Self {
        History {
            slots: [*frames, *frames],
            oldest: oldest % F.max(1),
        }
    }

    /// The newest frame.
    pub fn newest(&self) -> Option<&[f32; N]> {
        self.frame(F.wrapping_sub(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_oldest_first_and_contiguous() {
        let mut h = History::<3, 4>::new();
        assert_eq!(h.window(), &[0.0; 12]);
        for t in 1..=6 {
            h.push(&[t as f32; 3]);
        }
        let w: [f32; 12] = h.window().try_into().unwrap();
        assert_eq!(w, [3., 3., 3., 4., 4., 4., 5., 5., 5., 6., 6., 6.]);
        assert_eq!(h.newest(), Some(&[6.0; 3]));
        h.reset();
        assert_eq!(h.window(), &[0.0; 12]);
    }
}
