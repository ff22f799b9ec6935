//! Scrolling a table taller than its area: the first row shown, moved by keys and kept in
//! range as the table and the area change.

use std::ops::Range;

/// A move through a table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Nav {
    /// One row up.
    Up,
    /// One row down.
    Down,
    /// One page up.
    PageUp,
    /// One page down.
    PageDown,
    /// To the first row.
    Home,
    /// To the last page.
    End,
}

/// The first row shown.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Scroll {
    /// Index of the first row shown.
    pub offset: usize,
}

impl Scroll {
    /// Moves by `nav` in a table of `total` rows of which `visible` fit.
    pub fn apply(&mut self, nav: Nav, visible: usize, total: usize) {
        let page = visible.max(1);
        self.offset = match nav {
            Nav::Up => self.offset.saturating_sub(1),
            Nav::Down => self.offset + 1,
            Nav::PageUp => self.offset.saturating_sub(page),
            Nav::PageDown => self.offset + page,
            Nav::Home => 0,
            Nav::End => usize::MAX,
        };
        self.clamp(visible, total);
    }

    /// Keeps the offset where a full page still shows.
    pub fn clamp(&mut self, visible: usize, total: usize) {
        self.offset = self.offset.min(total.saturating_sub(visible));
    }

    /// The rows shown of `total` when `visible` fit.
    pub fn window(&self, visible: usize, total: usize) -> Range<usize> {
        let start = self.offset.min(total.saturating_sub(visible));
        start..(start + visible).min(total)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scrolling_stays_within_the_table() {
        let mut s = Scroll::default();
        s.apply(Nav::Up, 5, 20);
        assert_eq!(s.window(5, 20), 0..5);
        s.apply(Nav::Down, 5, 20);
        assert_eq!(s.window(5, 20), 1..6);
        s.apply(Nav::PageDown, 5, 20);
        assert_eq!(s.offset, 6);
        s.apply(Nav::End, 5, 20);
        assert_eq!(s.window(5, 20), 15..20);
        s.apply(Nav::PageDown, 5, 20);
        assert_eq!(s.offset, 15, "not past the last page");
        s.apply(Nav::PageUp, 5, 20);
        assert_eq!(s.offset, 10);
        s.apply(Nav::Home, 5, 20);
        assert_eq!(s.offset, 0);
        // a table that fits shows whole, whatever the offset was
        s.offset = 7;
        assert_eq!(s.window(5, 3), 0..3);
    }
}
