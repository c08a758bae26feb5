//! Filling the caller's observation and done buffers without panicking on a short one.

/// Writes `parts` one after the other into `out` as f32, stopping where `out` ends.
pub(crate) fn write_f32<const N: usize>(out: &mut [f32], parts: [&[f64]; N]) {
    for (o, x) in out.iter_mut().zip(parts.iter().flat_map(|p| p.iter())) {
        *o = *x as f32;
    }
}

/// Copies `values` into `out` as far as both go (a short caller buffer must not panic).
pub(crate) fn copy_into<T: Copy>(out: &mut [T], values: &[T]) {
    debug_assert_eq!(out.len(), values.len());
    for (o, v) in out.iter_mut().zip(values) {
        *o = *v;
    }
}
