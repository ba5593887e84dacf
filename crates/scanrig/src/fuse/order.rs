//! [`lesser`] and [`greater`]: the minimum and maximum of two numbers that are not NaN.
//!
//! `f64::min` and `f32::min` must return the other argument when one is NaN, which costs a
//! comparison and a blend around each `minsd`/`minps` instruction. The rasteriser, the mesh
//! rule and the silhouette guard's minimum filter take minima of pixels, lengths and depths
//! that are never NaN (they come from finite returns; an empty z-buffer cell is +∞), many
//! per triangle or per pixel, so they compare plainly. With a NaN argument the result is one
//! of the two, unspecified which.

#[inline]
pub(crate) fn lesser<T: PartialOrd>(a: T, b: T) -> T {
    if a < b { a } else { b }
}

#[inline]
pub(crate) fn greater<T: PartialOrd>(a: T, b: T) -> T {
    if a > b { a } else { b }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_ordered_as_by_min_and_max() {
        for (a, b) in [
            (1.0, 2.0),
            (2.0, 1.0),
            (-0.5, 0.25),
            (3.0, 3.0),
            (f64::INFINITY, 0.0),
        ] {
            assert_eq!(lesser(a, b), a.min(b));
            assert_eq!(greater(a, b), a.max(b));
            let (a, b) = (a as f32, b as f32);
            assert_eq!(lesser(a, b), a.min(b));
        }
    }
}
