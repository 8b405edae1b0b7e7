//! Report figures for `armlab check --report`: plotted PNGs ([`plot`]) that the check scripts
//! ask for through `check.figure`, next to the tables and CSV files of the report; and pictures
//! of a terminal's screen ([`picture`]) for the book.

pub mod picture;
pub mod plot;
