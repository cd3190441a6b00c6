//! A legend column beside a chart: rows of swatches (rects or a line, never circles, so the
//! circle count stays the data's) and text, top to bottom.

use plotters::prelude::*;

use super::{fail, label, Root};

pub(super) struct Legend<'a, 'b> {
    area: &'a Root<'b>,
    x: i32,
    y: i32,
}

const ROW: i32 = 20;
const TOP: i32 = 44;
const SWATCH: i32 = 12;

impl<'a, 'b> Legend<'a, 'b> {
    /// Starts near the area's top-left corner (coordinates are the area's own).
    pub fn new(area: &'a Root<'b>) -> Self {
        Legend { area, x: 6, y: TOP }
    }

    pub fn heading(&mut self, text: &str) -> Result<(), String> {
        if self.y > TOP {
            self.y += ROW / 2;
        }
        label(self.area, (self.x, self.y), text, 14)?;
        self.y += ROW;
        Ok(())
    }

    pub fn text(&mut self, text: &str) -> Result<(), String> {
        label(self.area, (self.x, self.y), text, 12)?;
        self.y += ROW;
        Ok(())
    }

    /// A filled square of `colour`, then `text`.
    pub fn swatch(&mut self, colour: RGBColor, text: &str) -> Result<(), String> {
        self.ramp(&[colour], text)
    }

    /// Adjacent squares showing `colours` left to right (a light-to-dark ramp), then `text`.
    pub fn ramp(&mut self, colours: &[RGBColor], text: &str) -> Result<(), String> {
        let half = SWATCH / 2;
        for (k, c) in colours.iter().enumerate() {
            let x = self.x + k as i32 * SWATCH;
            self.area
                .draw(&Rectangle::new(
                    [(x, self.y - half), (x + SWATCH, self.y + half)],
                    c.filled(),
                ))
                .map_err(fail)?;
        }
        let width = colours.len() as i32 * SWATCH;
        self.after_swatch(width, text)
    }

    /// A short line in `style`, then `text`.
    pub fn line(&mut self, style: ShapeStyle, text: &str) -> Result<(), String> {
        self.area
            .draw(&PathElement::new(
                vec![(self.x, self.y), (self.x + 2 * SWATCH, self.y)],
                style,
            ))
            .map_err(fail)?;
        self.after_swatch(2 * SWATCH, text)
    }

    fn after_swatch(&mut self, width: i32, text: &str) -> Result<(), String> {
        label(self.area, (self.x + width + 6, self.y), text, 12)?;
        self.y += ROW;
        Ok(())
    }
}
