//! The time shown: which row of the episode the body view draws and the plots' cursor marks,
//! whether it plays, and how fast. One clock for both panels and every plot, so the body, its
//! ghosts and the cursor always show the same step.
//!
//! Playing advances the row by the frame's elapsed time at the system's own pace (one row
//! per control step dt: Hopper and Walker2d 125 rows a second, HalfCheetah 20) times the
//! chosen speed, and wraps to the first row after the last. Pure arithmetic on numbers the
//! app passes in, so the tests drive it without a clock.

/// The speeds offered, as multiples of real time.
pub const SPEEDS: [f64; 6] = [0.1, 0.25, 0.5, 1.0, 2.0, 4.0];

/// The longest frame that counts in full: a frame that took longer (a tab in the
/// background, a slow first frame) moves the time on by this much only, so the body does
/// not jump.
pub const MAX_FRAME_SECONDS: f64 = 0.1;

/// Where the time stands.
#[derive(Clone, Debug, PartialEq)]
pub struct Playback {
    /// The row shown, 0..len.
    pub frame: usize,
    pub playing: bool,
    /// Multiple of real time (one of [`SPEEDS`]).
    pub speed: f64,
    /// The fraction of a row played but not yet shown.
    carry: f64,
}

impl Default for Playback {
    fn default() -> Self {
        Playback {
            frame: 0,
            playing: false,
            speed: 1.0,
            carry: 0.0,
        }
    }
}

impl Playback {
    /// Moves the time on by `elapsed` seconds (at most [`MAX_FRAME_SECONDS`]) when playing,
    /// for an episode of `len` rows whose control step is `dt` seconds; wraps after the last
    /// row. True when the row shown changed.
    pub fn tick(&mut self, elapsed: f64, dt: f64, len: usize) -> bool {
        if !self.playing || len == 0 || dt.is_nan() || dt <= 0.0 {
            return false;
        }
        let before = self.frame;
        self.carry += elapsed.clamp(0.0, MAX_FRAME_SECONDS) * self.speed / dt;
        let rows = self.carry.floor();
        self.carry -= rows;
        self.frame = (self.frame.min(len - 1) + rows as usize) % len;
        self.frame != before
    }

    /// Shows row `frame` (clamped to the episode's `len` rows); the time does not jump
    /// ahead by what was carried.
    pub fn seek(&mut self, frame: usize, len: usize) {
        self.frame = frame.min(len.saturating_sub(1));
        self.carry = 0.0;
    }

    /// Back to the first row (a new episode), playing or not as before.
    pub fn rewind(&mut self) {
        self.seek(0, 1);
    }

    /// Plays or pauses; playing from the last row starts again from the first.
    pub fn toggle(&mut self, len: usize) {
        self.playing = !self.playing;
        if self.playing && len > 0 && self.frame + 1 >= len {
            self.rewind();
        }
    }

    /// Sets the speed (clamped to the offered range).
    pub fn set_speed(&mut self, speed: f64) {
        self.speed = speed.clamp(SPEEDS[0], SPEEDS[SPEEDS.len() - 1]);
    }

    /// Steps `delta` rows back or on (paused stepping), clamped to the episode.
    pub fn step_by(&mut self, delta: isize, len: usize) {
        let f = self.frame as isize + delta;
        self.seek(f.max(0) as usize, len);
    }

    /// The row shown, for an episode of `len` rows (the time may stand past a shorter
    /// episode's end until the next tick or seek).
    pub fn row(&self, len: usize) -> usize {
        self.frame.min(len.saturating_sub(1))
    }
}

/// Where row `t` stands in a rollout reset to the truth every `h` rows: the last reset row
/// at or before `t` (0, h, 2h, …) and the rows since it. A reset row itself shows the
/// prediction that ended the segment before it (the core's [`Rollout`](rlsysid_core::Rollout)
/// rows), so at `t = kh` this says (kh, 0) but the drawn prediction is still the old
/// segment's last one, and from `kh + 1` on it starts again from the truth.
pub fn since_reset(t: usize, h: usize) -> (usize, usize) {
    let h = h.max(1);
    let r = t / h * h;
    (r, t - r)
}
