//! The plot kinds: each turns the caller's data into a [`Figure`](crate::figure::Figure) (ranges,
//! ticks, items, legend), which [`render`](crate::render) then draws.

pub(crate) mod boxes;
pub(crate) mod histogram;
pub(crate) mod lines;
pub(crate) mod xy;
