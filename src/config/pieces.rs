//! The workcell's pieces as one domain model: the six block colours (an enum with names and
//! rendering RGB) and the two cube sizes of `[cubes]` in `config/workcell.toml`, with the
//! threshold between them derived from the sides (never written as a number anywhere else).

use super::BadValue;
use std::fmt;

/// A block colour. The order is the rainbow order the events rank by (red first).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Colour {
    /// Red.
    Red,
    /// Orange.
    Orange,
    /// Yellow.
    Yellow,
    /// Green.
    Green,
    /// Blue.
    Blue,
    /// Purple (violet).
    Purple,
}

impl Colour {
    /// Every colour in rainbow order.
    pub const ALL: [Colour; 6] = [
        Colour::Red,
        Colour::Orange,
        Colour::Yellow,
        Colour::Green,
        Colour::Blue,
        Colour::Purple,
    ];

    /// The name scripts and config files use ("red", …).
    pub fn name(self) -> &'static str {
        match self {
            Colour::Red => "red",
            Colour::Orange => "orange",
            Colour::Yellow => "yellow",
            Colour::Green => "green",
            Colour::Blue => "blue",
            Colour::Purple => "purple",
        }
    }

    /// The colour of a name, or an error quoting it and listing the names.
    pub fn parse(name: &str) -> Result<Colour, BadValue> {
        Colour::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| BadValue(format!("colour {name:?}: use {}", Colour::names())))
    }

    /// "red, orange, yellow, green, blue or purple", for messages.
    pub fn names() -> String {
        let names: Vec<&str> = Colour::ALL.iter().map(|c| c.name()).collect();
        format!(
            "{} or {}",
            names[..names.len() - 1].join(", "),
            names[names.len() - 1]
        )
    }

    /// Place in the rainbow (0 = red).
    pub fn rank(self) -> usize {
        self as usize
    }

    /// The painted wood's RGB, as the simulator renders it.
    pub fn rgb(self) -> [u8; 3] {
        match self {
            Colour::Red => [200, 30, 35],
            Colour::Orange => [235, 120, 25],
            Colour::Yellow => [235, 210, 40],
            Colour::Green => [40, 160, 60],
            Colour::Blue => [35, 80, 190],
            Colour::Purple => [120, 50, 150],
        }
    }
}

impl fmt::Display for Colour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A cube's size class.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CubeSize {
    /// The larger cube.
    Large,
    /// The smaller cube.
    Small,
}

impl CubeSize {
    /// Both, larger first.
    pub const ALL: [CubeSize; 2] = [CubeSize::Large, CubeSize::Small];

    /// "large" or "small".
    pub fn name(self) -> &'static str {
        match self {
            CubeSize::Large => "large",
            CubeSize::Small => "small",
        }
    }

    /// The size of a name, or an error quoting it.
    pub fn parse(name: &str) -> Result<CubeSize, BadValue> {
        CubeSize::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| BadValue(format!("size {name:?}: use large or small")))
    }
}

impl fmt::Display for CubeSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The two cube sides of the workcell (`[cubes]`, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cubes {
    /// A large cube's side (mm).
    pub large_mm: f64,
    /// A small cube's side (mm).
    pub small_mm: f64,
}

impl Cubes {
    /// Checks the sides: positive, finite, the large one larger.
    pub fn new(large_mm: f64, small_mm: f64) -> Result<Cubes, BadValue> {
        if !(small_mm.is_finite() && small_mm > 0.0 && large_mm.is_finite() && large_mm > small_mm)
        {
            return Err(BadValue(format!(
                "large = {large_mm}, small = {small_mm}: both are cube sides in mm, the large one larger"
            )));
        }
        Ok(Cubes { large_mm, small_mm })
    }

    /// The side of a size class (mm).
    pub fn side(&self, size: CubeSize) -> f64 {
        match size {
            CubeSize::Large => self.large_mm,
            CubeSize::Small => self.small_mm,
        }
    }

    /// The side between the two classes (mm): a measured side above it is large. The midpoint,
    /// so a measurement is given the class whose side is nearer.
    pub fn threshold_mm(&self) -> f64 {
        (self.large_mm + self.small_mm) / 2.0
    }

    /// The class of a cube of `side_mm`.
    pub fn class(&self, side_mm: f64) -> CubeSize {
        if side_mm > self.threshold_mm() {
            CubeSize::Large
        } else {
            CubeSize::Small
        }
    }

    /// The class whose side is within `tolerance_mm` of `side_mm`, if any.
    pub fn matching(&self, side_mm: f64, tolerance_mm: f64) -> Option<CubeSize> {
        let c = self.class(side_mm);
        ((side_mm - self.side(c)).abs() <= tolerance_mm).then_some(c)
    }
}

/// What a piece is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// A cube of side `size` (the lab's blocks).
    Cube,
    /// An upright cylinder: diameter and height `size`.
    Cylinder,
    /// A half cylinder lying on its flat face: radius `size / 2`, length `size`.
    Semicircle,
    /// A wedge: footprint `1.5 size × size`, rising from 0 to `size` along its length.
    Wedge,
    /// An arch: a `2 size × size × size` box with a half-cylinder of radius `size / 2` cut out
    /// of its underside.
    Arch,
    /// An upright square bar: footprint `size × size`, height `2.4 size` (a 25 mm bar stands
    /// 60 mm tall: its top is a small cube's face at a height no stack of cubes has).
    Post,
}

/// A post's height over its side.
const POST_HEIGHT: f64 = 2.4;

impl Shape {
    /// Every shape, for parsing and random scenes.
    pub const ALL: [Shape; 6] = [
        Shape::Cube,
        Shape::Cylinder,
        Shape::Semicircle,
        Shape::Wedge,
        Shape::Arch,
        Shape::Post,
    ];

    /// Its name in configs and Lua.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Cube => "cube",
            Shape::Cylinder => "cylinder",
            Shape::Semicircle => "semicircle",
            Shape::Wedge => "wedge",
            Shape::Arch => "arch",
            Shape::Post => "post",
        }
    }

    /// The shape called `name`.
    pub fn parse(name: &str) -> Result<Shape, BadValue> {
        Shape::ALL
            .iter()
            .copied()
            .find(|s| s.name() == name)
            .ok_or_else(|| {
                BadValue(format!(
                    "shape \"{name}\": use cube, cylinder, semicircle, wedge, arch or post"
                ))
            })
    }

    /// Half extents of the bounding box in the piece's frame (x, y, and the full height) (mm).
    pub fn extents(self, size: f64) -> [f64; 3] {
        let h = size / 2.0;
        match self {
            Shape::Cube | Shape::Cylinder => [h, h, size],
            Shape::Semicircle => [h, h, h],
            Shape::Wedge => [0.75 * size, h, size],
            Shape::Arch => [size, h, size],
            Shape::Post => [h, h, POST_HEIGHT * size],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_names_round_trip_and_a_wrong_one_lists_them() {
        for c in Colour::ALL {
            assert_eq!(Colour::parse(c.name()), Ok(c));
            assert_eq!(c.to_string(), c.name());
        }
        let e = Colour::parse("violet").unwrap_err();
        assert!(
            e.to_string().contains("\"violet\"")
                && e.to_string().contains("red, orange")
                && e.to_string().contains("or purple"),
            "{e}"
        );
        assert!(Colour::Red.rank() < Colour::Purple.rank());
    }

    #[test]
    fn the_threshold_is_the_midpoint_of_the_sides() {
        let c = Cubes::new(40.0, 20.0).unwrap();
        assert_eq!(c.threshold_mm(), 30.0);
        assert_eq!(c.class(30.1), CubeSize::Large);
        assert_eq!(c.class(29.9), CubeSize::Small);
        assert_eq!(c.matching(44.0, 5.0), Some(CubeSize::Large));
        assert_eq!(c.matching(46.0, 5.0), None);
        assert!(Cubes::new(20.0, 40.0).is_err());
        assert!(Cubes::new(f64::NAN, 20.0).is_err());
        assert_eq!(CubeSize::parse("large"), Ok(CubeSize::Large));
        assert!(
            CubeSize::parse("huge")
                .unwrap_err()
                .to_string()
                .contains("\"huge\"")
        );
    }
}
