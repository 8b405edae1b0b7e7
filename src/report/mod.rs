//! Report figures for `armlab check --report`: plotted PNGs ([`plot`]) that the check scripts
//! ask for through `check.figure`, next to the tables and CSV files of the report.

pub mod plot;
