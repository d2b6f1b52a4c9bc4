//! Half-open integer rectangles `[x0, x1) x [y0, y1)` of pixels: canvas tiles, image bounding
//! boxes, and the regions of each pyramid level a tile needs.

/// Pixels `x0 .. x1` by `y0 .. y1` (empty when `x1 <= x0` or `y1 <= y0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Area {
    pub x0: i64,
    pub y0: i64,
    pub x1: i64,
    pub y1: i64,
}

impl Area {
    pub const EMPTY: Area = Area { x0: 0, y0: 0, x1: 0, y1: 0 };

    pub fn new(x0: i64, y0: i64, x1: i64, y1: i64) -> Area {
        Area { x0, y0, x1, y1 }
    }

    /// `width x height` pixels from (0, 0).
    pub fn of_size(width: usize, height: usize) -> Area {
        Area { x0: 0, y0: 0, x1: width as i64, y1: height as i64 }
    }

    pub fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }

    pub fn width(&self) -> usize {
        (self.x1 - self.x0).max(0) as usize
    }

    pub fn height(&self) -> usize {
        (self.y1 - self.y0).max(0) as usize
    }

    pub fn pixels(&self) -> usize {
        self.width() * self.height()
    }

    /// The common part (possibly empty).
    pub fn intersect(&self, o: &Area) -> Area {
        Area { x0: self.x0.max(o.x0), y0: self.y0.max(o.y0), x1: self.x1.min(o.x1), y1: self.y1.min(o.y1) }
    }

    /// The smallest rectangle holding both (an empty one is ignored).
    pub fn hull(&self, o: &Area) -> Area {
        if self.is_empty() {
            return *o;
        }
        if o.is_empty() {
            return *self;
        }
        Area { x0: self.x0.min(o.x0), y0: self.y0.min(o.y0), x1: self.x1.max(o.x1), y1: self.y1.max(o.y1) }
    }

    /// Grown by `d` pixels on every side.
    pub fn dilate(&self, d: i64) -> Area {
        Area { x0: self.x0 - d, y0: self.y0 - d, x1: self.x1 + d, y1: self.y1 + d }
    }

    /// Whether pixel (x, y) is inside.
    pub fn contains(&self, x: i64, y: i64) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }

    /// Whether `o` lies inside (an empty `o` always does).
    pub fn contains_area(&self, o: &Area) -> bool {
        o.is_empty() || (o.x0 >= self.x0 && o.y0 >= self.y0 && o.x1 <= self.x1 && o.y1 <= self.y1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_operations() {
        let a = Area::new(0, 0, 10, 5);
        let b = Area::new(8, 3, 20, 9);
        assert_eq!(a.intersect(&b), Area::new(8, 3, 10, 5));
        assert_eq!(a.hull(&b), Area::new(0, 0, 20, 9));
        assert!(a.intersect(&Area::new(10, 0, 12, 5)).is_empty());
        assert_eq!(Area::EMPTY.hull(&b), b);
        assert_eq!(a.dilate(2), Area::new(-2, -2, 12, 7));
        assert_eq!((a.width(), a.height(), a.pixels()), (10, 5, 50));
        assert!(a.contains(9, 4) && !a.contains(10, 4));
        assert!(a.contains_area(&Area::new(1, 1, 3, 3)) && !a.contains_area(&b));
    }
}
