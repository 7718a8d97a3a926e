//! Actuator limits on polynomial inputs (protocol.md "Actuator limits"): clip(u, −U, U) over a
//! segment is piecewise polynomial, its breakpoints the real roots of
//! u(τ) ∓ U inside the segment. [`pieces`] splits a segment there, so a
//! chain advances exactly through each piece (its flow is exact under any
//! polynomial, and a clipped piece is the constant ±U).

use crate::poly::{CAP, Poly};

/// Most pieces of one clipped segment: the crossings of +U and of −U
/// (each at most CAP − 1) split it into at most 2·CAP − 1 pieces.
const MAX_PIECES: usize = 2 * CAP;

/// One piece of a clipped segment: [start, end] in local time and the
/// input over it in local time from `start`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Piece {
    /// Start (local time of the segment).
    pub start: f64,
    /// End.
    pub end: f64,
    /// Clipped to ±U (the input is then that constant).
    pub clipped: bool,
    /// The applied input over the piece, from its start.
    pub input: Poly,
}

/// The pieces of clip(u, −lim, lim) over [0, len], in order.
pub(crate) struct Pieces {
    list: [Option<Piece>; MAX_PIECES],
    n: usize,
}

impl Pieces {
    /// The pieces, in order.
    pub(crate) fn iter(&self) -> impl Iterator<Item = &Piece> {
        self.list[..self.n].iter().flatten()
    }
}

/// Splits [0, len] where |u| crosses `lim`; each piece is clipped or not
/// by the sign of u at its middle.
pub(crate) fn pieces(u: &Poly, len: f64, lim: f64) -> Pieces {
    let mut breaks = [0.0; 2 * CAP + 1];
    let mut scratch = [0.0; CAP];
    let mut m = 1;
    for level in [lim, -lim] {
        let k = u.crossings(level, len, &mut scratch);
        breaks[m..m + k].copy_from_slice(&scratch[..k]);
        m += k;
    }
    breaks[1..m].sort_unstable_by(f64::total_cmp);
    breaks[m] = len;
    let mut out = Pieces {
        list: [None; MAX_PIECES],
        n: 0,
    };
    for w in breaks[..=m].windows(2) {
        let (start, end) = (w[0], w[1]);
        if !(end > start) {
            continue;
        }
        let mid = u.eval(0.5 * (start + end));
        let (clipped, input) = if mid > lim {
            (true, Poly::new(&[lim]))
        } else if mid < -lim {
            (true, Poly::new(&[-lim]))
        } else {
            (false, u.shift(start))
        };
        out.list[out.n] = Some(Piece {
            start,
            end,
            clipped,
            input,
        });
        out.n += 1;
    }
    out
}

/// The total length of the union of `intervals` (sorted in place).
pub(crate) fn union_length(intervals: &mut [(f64, f64)]) -> f64 {
    intervals.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut total = 0.0;
    let mut current: Option<(f64, f64)> = None;
    for &(a, b) in intervals.iter() {
        current = match current {
            Some((s, e)) if a <= e => Some((s, e.max(b))),
            Some((s, e)) => {
                total += e - s;
                Some((a, b))
            }
            None => Some((a, b)),
        };
    }
    if let Some((s, e)) = current {
        total += e - s;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cubic_clipped_around_its_minimum() {
        // u = 4τ³ − 6τ² + 0.5 on [0, 1.5], |u| ≤ 1: clipped below around
        // its minimum u(1) = −1.5, unclipped before and after.
        let u = Poly::new(&[0.5, 0.0, -6.0, 4.0]);
        let p = pieces(&u, 1.5, 1.0);
        let list: Vec<&Piece> = p.iter().collect();
        assert_eq!(list.len(), 3);
        assert!(list[1].clipped && !list[0].clipped && !list[2].clipped);
        assert_eq!(list[0].start, 0.0);
        assert_eq!(list.last().unwrap().end, 1.5);
        for w in list.windows(2) {
            assert_eq!(w[0].end, w[1].start);
        }
        for piece in &list {
            let mid = 0.5 * (piece.start + piece.end);
            let want = u.eval(mid).clamp(-1.0, 1.0);
            let got = piece.input.eval(mid - piece.start);
            assert!((got - want).abs() < 1e-12, "{piece:?}");
            // At a breakpoint |u| = U.
            if piece.start > 0.0 {
                assert!((u.eval(piece.start).abs() - 1.0).abs() < 1e-12);
            }
        }
        assert!(list.iter().any(|p| p.clipped));
    }

    #[test]
    fn union_of_overlapping_intervals() {
        let mut v = [(2.0, 3.0), (0.0, 1.0), (0.5, 1.5), (3.0, 3.5)];
        assert!((union_length(&mut v) - 3.0).abs() < 1e-15);
        assert_eq!(union_length(&mut []), 0.0);
    }
}
